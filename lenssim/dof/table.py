"""Depth-of-field table: hyperfocal distance, near/far limits of acceptable sharpness, total DOF.

The standard formulas of photographers' DOF calculators (distances from the lens, thin lens),
as given by S. F. Ray, *Applied Photographic Optics*, 3rd ed. (Focal Press 2002), §7 "Depth of
field", and by the Wikipedia article "Depth of field" (section "Derivation of the DOF
formulae"; the same formulas as DOFMaster's calculator):

    H   = f² / (N·c) + f                          hyperfocal distance
    D_n = s·(H − f) / (H + s − 2f)                near limit
    D_f = s·(H − f) / (H − s)        (s < H)      far limit; infinite for s ≥ H
    DOF = D_f − D_n

with f the focal length, N the f-number, c the acceptable circle of confusion (on the sensor)
and s the focus distance. They are exactly the depths at which the thin-lens blur disk
c(z) = (f/N)·f·|z − s| / (z·(s − f)) (:func:`lenssim.camera.thinlens.circle_of_confusion`, what
the renderer draws) equals c: solving c(z) = c for z < s gives z = f²·s / (f² + N·c·(s − f)),
which is D_n; for z > s, z = f²·s / (f² − N·c·(s − f)) = D_f.

The default acceptable CoC is the sensor diagonal / 1500 (the "Zeiss formula" variant used by
most calculators: 0.0288 mm for 36 × 24 mm, often rounded to 0.029 or 0.03 mm).

Units: metres inside; the command line speaks mm (focal length, CoC) and m (distances).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Full-frame 35 mm sensor (width, height) in metres: the default when no sensor is given.
FULL_FRAME_M = (0.036, 0.024)
COC_DIAGONAL_DIVISOR = 1500.0


def default_coc(sensor_width_m: float, sensor_height_m: float) -> float:
    """Acceptable circle of confusion = sensor diagonal / 1500 (metres)."""
    return math.hypot(sensor_width_m, sensor_height_m) / COC_DIAGONAL_DIVISOR


def hyperfocal(focal_length_m, f_number, coc_m):
    """Hyperfocal distance H = f²/(N·c) + f (metres); arrays broadcast.

    focal_length_m: f > 0; f_number: N > 0; coc_m: acceptable CoC c > 0 (on the sensor).
    Focused at H, everything from exactly H/2 to infinity is acceptably sharp.
    """
    f = np.asarray(focal_length_m, np.float64)
    out = f * f / (np.asarray(f_number, np.float64) * np.asarray(coc_m, np.float64)) + f
    return out if out.shape else float(out)


def near_limit(focus_m, focal_length_m, f_number, coc_m):
    """Near limit of acceptable sharpness D_n = s(H − f)/(H + s − 2f) (metres)."""
    s = np.asarray(focus_m, np.float64)
    f = np.asarray(focal_length_m, np.float64)
    h = hyperfocal(f, f_number, coc_m)
    out = s * (h - f) / (h + s - 2.0 * f)
    return out if np.ndim(out) else float(out)


def far_limit(focus_m, focal_length_m, f_number, coc_m):
    """Far limit D_f = s(H − f)/(H − s) for s < H, ``inf`` for s ≥ H (metres)."""
    s = np.asarray(focus_m, np.float64)
    f = np.asarray(focal_length_m, np.float64)
    h = hyperfocal(f, f_number, coc_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(s < h, s * (h - f) / (h - s), np.inf)
    return out if np.ndim(out) else float(out)


@dataclasses.dataclass(frozen=True)
class DofRow:
    """One line of a DOF table; lengths in metres (``inf`` where unbounded)."""

    focal_length_m: float
    f_number: float
    focus_m: float
    coc_m: float
    hyperfocal_m: float
    near_m: float
    far_m: float

    @property
    def total_m(self) -> float:
        return self.far_m - self.near_m

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["total_m"] = self.total_m
        return d


def dof_table(focal_length_m: float, f_numbers, focus_distances_m, coc_m: float) -> list[DofRow]:
    """Rows for every (f-number, focus distance) pair, f-numbers varying slowest.

    Raises ``ValueError`` for non-positive or non-finite inputs, or a focus distance not
    beyond the focal length (nothing closer than f can be focused).
    """
    f = float(focal_length_m)
    c = float(coc_m)
    for name, v in (("focal length", f), ("CoC", c)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number (got {v!r})")
    rows = []
    for n in f_numbers:
        n = float(n)
        if not (math.isfinite(n) and n > 0):
            raise ValueError(f"f-number must be a positive number (got {n!r})")
        h = hyperfocal(f, n, c)
        for s in focus_distances_m:
            s = float(s)
            if not s > f or math.isnan(s):
                raise ValueError(f"focus distance must exceed the focal length {f:g} m (got {s!r})")
            rows.append(DofRow(f, n, s, c, h, near_limit(s, f, n, c), far_limit(s, f, n, c)))
    return rows


def _fmt_m(x: float) -> str:
    if math.isinf(x):
        return "inf"
    return f"{x:.3f}" if x < 100 else f"{x:.1f}"


def format_table(rows: list[DofRow]) -> str:
    """A plain-text table like a photographers' DOF calculator prints (metres, mm)."""
    if not rows:
        return ""
    head = (f"focal length {rows[0].focal_length_m * 1e3:g} mm, acceptable CoC {rows[0].coc_m * 1e3:.4f} mm\n"
            f"{'f-number':>8}  {'focus m':>8}  {'near m':>8}  {'far m':>8}  {'total m':>8}  {'hyperfocal m':>12}")
    lines = [head]
    for r in rows:
        lines.append(f"{'f/' + format(r.f_number, 'g'):>8}  {_fmt_m(r.focus_m):>8}  {_fmt_m(r.near_m):>8}  "
                     f"{_fmt_m(r.far_m):>8}  {_fmt_m(r.total_m):>8}  {_fmt_m(r.hyperfocal_m):>12}")
    return "\n".join(lines)
