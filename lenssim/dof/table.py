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

Diffraction: a row's Airy diameter is 2.44·λ·N_w (:func:`lenssim.diffraction.optics.airy_diameter`)
at the working f-number N_w = N·s/(s − f) (the thin lens's image distance over the aperture
diameter, what the diffraction stage uses), and the row is *diffraction-limited* when that
diameter reaches the acceptable CoC, i.e. N_w ≥ N_d = c/(2.44·λ)
(:func:`lenssim.diffraction.optics.diffraction_limited_f_number`): beyond N_d stopping down
blurs more than the CoC allows everywhere, in focus too. The pixel criterion N_p is the same
with c = 2 pixel pitches (the Airy disk spanning two pixels, the usual "diffraction-limited
sensor" rule, e.g. Cambridge in Colour, "Diffraction limited photography"). λ defaults to
550 nm (green).

A lens system (``camera.model = "lens"``) gets the paraxial thick-lens rows of
:func:`lens_dof_table` instead (:mod:`lenssim.dof.thick`: EFL f, entrance pupil A = f/N, pupil
magnification m_p, depths from the entrance pupil): the near/far limits solve
c = A·f·|z − z_f|/(z·(z_f − f/m_p)) = CoC, the hyperfocal distance is the z_f at which the far
limit reaches infinity, z_f = f/m_p + A·f/c, and the working f-number is N·(1 + |m|/m_p) with
|m| = f/(z_f − f/m_p) the focus plane's magnification (the paraxial working f-number of finite
conjugates, N_w ≈ (1 − m/P)·N with m < 0 and P = m_p; Wikipedia, "F-number", §"Working
f-number"). With m_p = 1 and
the pupils at the principal planes these are the thin-lens rows.

Units: metres inside; the command line speaks mm (focal length, CoC) and m (distances).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.base.errors import UserError
from lenssim.diffraction.optics import airy_diameter, diffraction_limited_f_number

#: Full-frame 35 mm sensor (width, height) in metres: the default when no sensor is given.
FULL_FRAME_M = (0.036, 0.024)
COC_DIAGONAL_DIVISOR = 1500.0
#: Wavelength (m) of the table's diffraction columns unless one is given: green.
DEFAULT_WAVELENGTH_M = 550e-9
#: The pixel criterion: diffraction-limited once the Airy diameter spans this many pixel pitches.
AIRY_PIXELS = 2.0


def default_coc(sensor_width_m: float, sensor_height_m: float) -> float:
    """Acceptable circle of confusion = sensor diagonal / 1500 (metres)."""
    return math.hypot(sensor_width_m, sensor_height_m) / COC_DIAGONAL_DIVISOR


def acceptable_coc_for(camera, coc_m: float | None = None) -> float:
    """The CoC criterion: ``coc_m`` if given, else the camera's sensor diagonal / 1500."""
    if coc_m is not None:
        return float(coc_m)
    if not camera.pixel_pitch_m:
        raise UserError("the camera has no physical sensor size (give sensor_width_mm or --coc-mm)")
    return default_coc(camera.pixel_pitch_m[0] * camera.width, camera.pixel_pitch_m[1] * camera.height)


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
    wavelength_m: float = DEFAULT_WAVELENGTH_M
    #: 1 for the thin lens; a lens system's m_p (rows of :func:`lens_dof_table`).
    pupil_magnification: float = 1.0
    #: "thinlens" or "lens" (a lens system's paraxial thick-lens row).
    model: str = "thinlens"

    @property
    def total_m(self) -> float:
        return self.far_m - self.near_m

    @property
    def working_f_number(self) -> float:
        """N_w = N·(1 + |m|/m_p), |m| = f/(s − f/m_p): for the thin lens N·s/(s − f), its image
        distance over its aperture diameter."""
        m_p = self.pupil_magnification
        magnification = self.focal_length_m / (self.focus_m - self.focal_length_m / m_p)
        return self.f_number * (1.0 + magnification / m_p)

    @property
    def airy_m(self) -> float:
        """Airy diameter 2.44·λ·N_w (m) on the sensor."""

        return float(airy_diameter(self.wavelength_m, self.working_f_number))

    @property
    def diffraction_limited_f_number(self) -> float:
        """N_d = c/(2.44·λ): the working f-number whose Airy diameter is the acceptable CoC."""

        return float(diffraction_limited_f_number(self.coc_m, self.wavelength_m))

    @property
    def diffraction_limited(self) -> bool:
        """True when N_w ≥ N_d: the Airy disk alone is as large as the acceptable CoC."""
        return self.working_f_number >= self.diffraction_limited_f_number

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["total_m"] = self.total_m
        d.update(
            working_f_number=self.working_f_number,
            airy_m=self.airy_m,
            diffraction_limited_f_number=self.diffraction_limited_f_number,
            diffraction_limited=self.diffraction_limited,
        )
        return d


def pixel_limited_f_number(pixel_pitch_m: float, wavelength_m: float = DEFAULT_WAVELENGTH_M) -> float:
    """N_p: the working f-number whose Airy diameter spans :data:`AIRY_PIXELS` pixel pitches."""

    return float(diffraction_limited_f_number(AIRY_PIXELS * pixel_pitch_m, wavelength_m))


def dof_table(
    focal_length_m: float, f_numbers, focus_distances_m, coc_m: float, wavelength_m: float = DEFAULT_WAVELENGTH_M
) -> list[DofRow]:
    """Rows for every (f-number, focus distance) pair, f-numbers varying slowest; ``wavelength_m``
    (> 0) sets the rows' diffraction columns.

    Raises ``ValueError`` for non-positive or non-finite inputs, or a focus distance not
    beyond the focal length (nothing closer than f can be focused).
    """
    f = float(focal_length_m)
    c = float(coc_m)
    _check_positive(("focal length", f), ("CoC", c), ("wavelength", float(wavelength_m)))
    rows = []
    for n in f_numbers:
        n = float(n)
        _check_positive(("f-number", n))
        h = hyperfocal(f, n, c)
        for s in focus_distances_m:
            s = float(s)
            if not s > f or math.isnan(s):
                raise ValueError(f"focus distance must exceed the focal length {f:g} m (got {s!r})")
            rows.append(DofRow(f, n, s, c, h, near_limit(s, f, n, c), far_limit(s, f, n, c), float(wavelength_m)))
    return rows


def _check_positive(*named) -> None:
    """ValueError naming the first (name, value) pair whose value is not a finite number > 0."""
    for name, v in named:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number (got {v!r})")


def _fmt_m(x: float) -> str:
    if math.isinf(x):
        return "inf"
    return f"{x:.3f}" if x < 100 else f"{x:.1f}"


def lens_dof_table(
    optics, f_numbers, focus_distances_m, coc_m: float, wavelength_m: float = DEFAULT_WAVELENGTH_M
) -> list[DofRow]:
    """The rows of a lens system from its paraxial optics (:class:`lenssim.dof.thick.LensOptics`
    at any stop: the entrance pupil becomes f/N and the exit pupil m_p·f/N at each f-number);
    focus distances from the entrance pupil, > f/m_p. ``ValueError`` as :func:`dof_table`."""
    f, m_p = float(optics.efl_m), float(optics.pupil_magnification)
    c = float(coc_m)
    _check_positive(("CoC", c), ("wavelength", float(wavelength_m)))
    rows = []
    for n in f_numbers:
        n = float(n)
        _check_positive(("f-number", n))
        a = f / n
        o = dataclasses.replace(optics, entrance_pupil_diameter_m=a, exit_pupil_diameter_m=m_p * a)
        h = f / m_p + a * f / c
        for s in focus_distances_m:
            s = float(s)
            if not s > f / m_p or math.isnan(s):
                raise ValueError(
                    f"focus distance must exceed f/m_p = {f / m_p:g} m, the focal length seen from "
                    f"the entrance pupil (got {s!r})"
                )
            rows.append(
                DofRow(f, n, s, c, h, o.near_limit_m(s, c), o.far_limit_m(s, c), float(wavelength_m), m_p, "lens")
            )
    return rows


def format_table(rows: list[DofRow], pixel_pitch_m: float | None = None) -> str:
    """A plain-text table like a photographers' DOF calculator prints (metres, mm), with each
    row's Airy diameter and a ``*`` where it is diffraction-limited (N_w ≥ N_d); the second line
    gives N_d and, with ``pixel_pitch_m``, the pixel criterion N_p."""
    if not rows:
        return ""
    r0 = rows[0]
    limits = (
        f"diffraction-limited beyond f/{r0.diffraction_limited_f_number:.3g} "
        f"(working f-number; Airy 2.44·λ·N = CoC at {r0.wavelength_m * 1e9:g} nm)"
    )
    if pixel_pitch_m:
        limits += (
            f", f/{pixel_limited_f_number(pixel_pitch_m, r0.wavelength_m):.3g} for "
            f"{pixel_pitch_m * 1e6:g} µm pixels (Airy = {AIRY_PIXELS:g} px)"
        )
    head = (
        f"focal length {r0.focal_length_m * 1e3:g} mm, acceptable CoC {r0.coc_m * 1e3:.4f} mm\n"
        + (
            f"lens system: paraxial thick lens (EFL, pupil magnification m_p = {r0.pupil_magnification:.4g}), "
            "depths from the entrance pupil\n"
            if r0.model == "lens"
            else ""
        )
        + f"{limits}\n"
        f"{'f-number':>8}  {'focus m':>8}  {'near m':>8}  {'far m':>8}  {'total m':>8}  {'hyperfocal m':>12}"
        f"  {'Airy mm':>8}"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"{'f/' + format(r.f_number, 'g'):>8}  {_fmt_m(r.focus_m):>8}  {_fmt_m(r.near_m):>8}  "
            f"{_fmt_m(r.far_m):>8}  {_fmt_m(r.total_m):>8}  {_fmt_m(r.hyperfocal_m):>12}"
            f"  {r.airy_m * 1e3:>8.4f}{' *' if r.diffraction_limited else ''}"
        )
    if any(r.diffraction_limited for r in rows):
        lines.append("* diffraction-limited: the Airy disk alone is at least the acceptable CoC")
    return "\n".join(lines)
