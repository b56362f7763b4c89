"""Quantum efficiency and colour-filter curves (stage 2 of the sensor).

A :class:`Curve` is a piecewise-linear function of wavelength read from a CSV file
(``wavelength_nm, value``; ``#`` lines are comments and carry the citation; one optional header row).
QE values are electrons per incident photon, 0..1; filter transmissions are 0..1. Outside its
tabulated range a curve is 0.

The sensor's spectral response for colour k (k = R, G, B for a Bayer sensor, the single channel of
a monochrome one) is QE(λ)·T_k(λ) (electrons per photon). Two ways to apply it:

- **Spectral variants** — render each sensor colour directly with Mitsuba's ``specfilm`` using
  :func:`specfilm_responses`, f_k(λ) = QE(λ)·T_k(λ)·λ/(h·c) (electrons per joule), so the film holds
  ∫ L(λ)·f_k(λ) dλ, a detected-photon radiance (electrons·s⁻¹·m⁻²·sr⁻¹).
- **RGB variants** — the rendered channel c holds the radiance of a band B_c (default R 600–700,
  G 500–600, B 400–500 nm; :data:`DEFAULT_RGB_BANDS_M`), assumed spectrally flat within it. Then
  M[k, c] = (1/|B_c|) ∫_{B_c} QE(λ)·T_k(λ)·λ/(h·c) dλ (photons/J) turns band radiance into detected
  photons, :func:`response_matrix`. The diagonal gives each channel's effective QE
  η_kc = (1/|B_c|)∫ QE·T_k dλ and the centre wavelength λ_kc = ∫ QE·T_k·λ dλ / ∫ QE·T_k dλ
  (:func:`effective_qe`), reported in the truth; the off-diagonal terms are the filters' crosstalk.

Integration: the product of two piecewise-linear curves is piecewise quadratic; it is integrated with
the trapezoid rule on the union of all knots refined to ≤ 0.25 nm, which is exact to < 1e-5 relative
for the shipped curves.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError
from lenssim.sensor.radiometry import PLANCK_H, SPEED_OF_LIGHT_C

NM = 1e-9
#: Default bands of the R, G, B channels of an RGB render, in m (lo, hi).
DEFAULT_RGB_BANDS_M = ((600e-9, 700e-9), (500e-9, 600e-9), (400e-9, 500e-9))
_STEP_M = 0.25e-9


@dataclasses.dataclass(frozen=True, eq=False)  # hashed by identity (cached integrals)
class Curve:
    """Piecewise-linear spectral curve. ``wavelength_m`` strictly increasing (m); ``value`` 0..1."""

    wavelength_m: np.ndarray
    value: np.ndarray
    source: str = ""
    citation: str = ""

    def __call__(self, wavelength_m):
        return np.interp(wavelength_m, self.wavelength_m, self.value, left=0.0, right=0.0)

    @property
    def range_m(self) -> tuple[float, float]:
        return float(self.wavelength_m[0]), float(self.wavelength_m[-1])

    def to_truth(self) -> dict:
        return {
            "source": self.source,
            "citation": self.citation,
            "wavelength_nm": [round(float(w) / NM, 4) for w in self.wavelength_m],
            "value": [float(v) for v in self.value],
        }


def constant_curve(value: float, lo_m: float = 300e-9, hi_m: float = 1100e-9, source: str = "constant") -> Curve:
    return Curve(np.array([lo_m, hi_m]), np.array([value, value], dtype=np.float64), source, "constant value")


def make_curve(wavelength_nm, value, source: str, key: str, citation: str = "") -> Curve:
    """Validate arrays and build a :class:`Curve`; errors name ``source`` and ``key``."""
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    v = np.asarray(value, dtype=np.float64)
    if wl.ndim != 1 or wl.shape != v.shape or wl.size < 2:
        raise ConfigError(source, key, f"needs at least 2 (wavelength_nm, value) rows (got {wl.size})")
    if not (np.all(np.isfinite(wl)) and np.all(np.isfinite(v))):
        raise ConfigError(source, key, "contains a non-finite number")
    if np.any(np.diff(wl) <= 0):
        i = int(np.argmax(np.diff(wl) <= 0))
        raise ConfigError(
            source, key, f"wavelengths must be strictly increasing (row {i + 2}: {wl[i + 1]:g} nm after {wl[i]:g} nm)"
        )
    if wl[0] <= 0:
        raise ConfigError(source, key, f"wavelengths must be > 0 nm (got {wl[0]:g})")
    if np.any(v < 0) or np.any(v > 1):
        bad = v[(v < 0) | (v > 1)][0]
        raise ConfigError(source, key, f"values must be within 0..1 (got {bad:g}); QE and transmission are fractions")
    return Curve(wl * NM, v, source, citation)


def load_curve_csv(path: Path, key: str, column: int = 1) -> Curve:
    """Read ``wavelength_nm, value[, value...]`` rows; ``column`` picks the value column (1-based after λ)."""
    path = Path(path)
    src = str(path)
    if not inputfile.is_file(path):
        raise ConfigError(None, key, f"curve file not found: {src}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(src, key, f"is not a text CSV file (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise ConfigError(src, key, f"cannot be read ({exc.strerror or exc})") from None
    if "\0" in text:
        raise ConfigError(src, key, "is not a text CSV file (it holds NUL bytes)")
    comments, rows = [], []
    for n, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip():
            continue
        if row[0].lstrip().startswith("#"):
            comments.append(",".join(row).lstrip("# ").strip())
            continue
        try:
            rows.append([float(x) for x in row])
        except ValueError:
            if rows:  # a header row is allowed only before the data
                raise ConfigError(src, key, f"line {n}: not a number: {row}") from None
    if not rows:
        raise ConfigError(src, key, "no data rows")
    if any(len(r) <= column for r in rows):
        raise ConfigError(src, key, f"every row needs a wavelength and at least {column} value column(s)")
    arr = np.array([r[: column + 1] for r in rows])
    return make_curve(arr[:, 0], arr[:, column], src, key, " ".join(c for c in comments if c))


def _grid(lo: float, hi: float, *curves: Curve) -> np.ndarray:
    knots = [np.array([lo, hi])]
    for c in curves:
        w = c.wavelength_m
        knots.append(w[(w > lo) & (w < hi)])
    k = np.unique(np.concatenate(knots))
    pieces = []
    for a, b in zip(k[:-1], k[1:], strict=True):
        n = max(1, int(np.ceil((b - a) / _STEP_M)))
        pieces.append(np.linspace(a, b, n, endpoint=False))
    pieces.append(k[-1:])
    return np.concatenate(pieces)


def integrate(lo_m: float, hi_m: float, *curves: Curve, weight_wavelength: bool = False) -> float:
    """∫_lo^hi Π curves(λ) [· λ] dλ (m or m², per ``weight_wavelength``)."""
    if hi_m <= lo_m:
        return 0.0
    g = _grid(lo_m, hi_m, *curves)
    y = np.ones_like(g)
    for c in curves:
        y = y * c(g)
    if weight_wavelength:
        y = y * g
    return float(np.trapezoid(y, g))


def overlap_m(curve: Curve, lo_m: float, hi_m: float) -> float:
    a, b = curve.range_m
    return max(0.0, min(b, hi_m) - max(a, lo_m))


def check_overlap(curves: dict[str, Curve], lo_m: float, hi_m: float) -> None:
    """Raise ConfigError for any curve that does not overlap the rendered range [lo, hi] (m)."""
    for key, c in curves.items():
        if overlap_m(c, lo_m, hi_m) <= 0:
            a, b = c.range_m
            raise ConfigError(
                c.source or None,
                key,
                f"covers {a / NM:g}-{b / NM:g} nm, which does not overlap the rendered range "
                f"{lo_m / NM:g}-{hi_m / NM:g} nm",
            )


def response_matrix(qe: Curve, filters: list[Curve | None], bands_m=DEFAULT_RGB_BANDS_M) -> np.ndarray:
    """M[k, c] = (1/|B_c|) ∫_{B_c} QE·T_k·λ/(hc) dλ, photons (electrons) per joule; shape (K, C).

    ``filters``: one transmission curve per sensor colour k (``None``: no filter, T = 1).
    ``bands_m``: (lo, hi) in m for each rendered channel c.
    """
    out = np.zeros((len(filters), len(bands_m)))
    for k, f in enumerate(filters):
        curves = (qe,) if f is None else (qe, f)
        for c, (lo, hi) in enumerate(bands_m):
            out[k, c] = integrate(lo, hi, *curves, weight_wavelength=True) / ((hi - lo) * PLANCK_H * SPEED_OF_LIGHT_C)
    return out


def effective_qe(qe: Curve, filt: Curve | None, lo_m: float, hi_m: float) -> tuple[float, float]:
    """(η_eff, λ_centre_m) of one sensor colour over one band: mean QE·T and its QE·T-weighted centroid."""
    curves = (qe,) if filt is None else (qe, filt)
    s = integrate(lo_m, hi_m, *curves)
    if s <= 0:
        return 0.0, 0.5 * (lo_m + hi_m)
    return s / (hi_m - lo_m), integrate(lo_m, hi_m, *curves, weight_wavelength=True) / s


def specfilm_responses(
    qe: Curve, filters: list[Curve | None], lo_m: float = 360e-9, hi_m: float = 830e-9, step_m: float = 5e-9
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per sensor colour: (wavelengths in nm, f_k(λ) = QE·T_k·λ/(hc) in electrons/J) for ``specfilm``.

    Mitsuba's ``specfilm`` takes each channel's response as an ``irregular`` spectrum (wavelengths in
    nm) and does not normalise it: verified on Mitsuba 3.9.1, a box response of height 1 over 500–600 nm
    under a uniform spectral radiance of 1 gives 100.1 (tests/sensor/test_sensor_spectral.py). With scene
    spectra in W·m⁻²·sr⁻¹·nm⁻¹ each channel is then the detected-photon radiance in e⁻·s⁻¹·m⁻²·sr⁻¹,
    which :func:`lenssim.sensor.pipeline.simulate` takes with ``Optics(spectral=True)``.
    """
    wl = np.arange(lo_m, hi_m + 0.5 * step_m, step_m)
    out = []
    for f in filters:
        v = qe(wl) * (1.0 if f is None else f(wl)) * wl / (PLANCK_H * SPEED_OF_LIGHT_C)
        out.append((wl / NM, v))
    return out
