"""Checks every prescription passes, whichever format it was read from (:func:`validate`).

Each failure is a :class:`lenssim.base.errors.ConfigError` naming the file, the surface as the file
locates it (``Surface.where``: ``line 7`` for a pbrt or Zemax file, ``surfaces[3]`` for a
lenssim TOML file) and what is wrong, then what is allowed:

- every number finite; semi-diameters > 0; the last surface's thickness (to the sensor) ≥ 0;
- lengths of a lens, not of a landscape or an atom (:data:`MAX_LENGTH_MM`, :data:`MIN_LENGTH_MM`):
  |thickness| and semi-diameters at most 1 km, |radius| (0: flat) and semi-diameters at least
  1 nm, |radius| at most 10⁶ km (flatter than any lens can tell from flat: give 0), |conic| at
  most 10⁶;
- exactly one aperture stop;
- no semi-diameter larger than the surface can have: a sphere ends at h = |R|, a conic where
  1 − (1+k)·c²·h² reaches 0 (an oblate ellipsoid's rim, k > 0), a hyperboloid or paraboloid
  (k ≤ −1) never;
- consecutive surfaces do not cross inside their common clear aperture: with z_i the vertex
  positions and sag_i(h) the sag, z_i + sag_i(h) ≤ z_{i+1} + sag_{i+1}(h) + 1 µm for every h in
  [0, min(sd_i, sd_{i+1})] (sampled at 257 heights, the rim included).
  A negative thickness is therefore refused where the two surfaces overlap.
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.base.errors import ConfigError, RangeError
from lenssim.lenssystem.prescription import Prescription, Surface

#: How far (mm) a surface may reach past the next one before they count as crossing: published
#: prescriptions round to 0.001 mm or 0.01 mm, so elements that touch at the rim may overlap by
#: rounding.
CROSSING_TOLERANCE_MM = 1e-3

#: Heights sampled per surface pair for the crossing test (rim included).
CROSSING_SAMPLES = 257

#: The longest thickness or semi-diameter (mm) and the shortest non-zero |radius| or
#: semi-diameter (mm) a prescription may give; radii up to :data:`MAX_RADIUS_MM`, conics up to
#: :data:`MAX_CONIC` in magnitude. Beyond them the tracer's numbers overflow or lose all digits.
MAX_LENGTH_MM = 1e6
MIN_LENGTH_MM = 1e-6
MAX_RADIUS_MM = 1e12
MAX_CONIC = 1e6


def sag_mm(surface: Surface, h_mm):
    """The sag z(h) of ``surface`` (mm, > 0 where the surface bends towards +z) at heights
    ``h_mm`` (mm, 0 ≤ h ≤ its largest height, see :func:`max_height_mm`; numpy arrays):
    c·h²/(1 + √(1 − (1+k)·c²·h²)) + Σ A_{2i}·h^{2i}."""
    h = np.asarray(h_mm, np.float64)
    c, k = surface.curvature_per_mm, surface.conic
    h2 = h * h
    z = c * h2 / (1.0 + np.sqrt(np.maximum(1.0 - (1.0 + k) * c * c * h2, 0.0)))
    power = h2 * h2
    for a in surface.aspheric:
        z = z + a * power
        power = power * h2
    return z


def max_height_mm(surface: Surface) -> float:
    """The largest height at which ``surface``'s conic base exists (mm; inf for a flat
    surface, a paraboloid or a hyperboloid): 1/(|c|·√(1+k)) for 1 + k > 0."""
    c, k = surface.curvature_per_mm, surface.conic
    if c == 0 or 1.0 + k <= 0:
        return math.inf
    return 1.0 / (abs(c) * math.sqrt(1.0 + k))


def validate(lens: Prescription, source: str | None = None) -> Prescription:
    """``lens`` unchanged when it passes every check above; raises ConfigError (``source``: the
    file as the user named it) at the first failure."""
    surfaces = lens.surfaces
    if not surfaces:
        raise ConfigError(source, None, "no surfaces (a lens needs at least one refracting surface and a stop)")
    for s in surfaces:
        _check_numbers(s, source)
    stops = [i for i, s in enumerate(surfaces) if s.is_stop]
    if not stops:
        raise ConfigError(
            source,
            None,
            "no aperture stop (mark exactly one surface as the stop: " + _stop_hint(surfaces[0].where) + ")",
        )
    if len(stops) > 1:
        first, second = surfaces[stops[0]], surfaces[stops[1]]
        raise ConfigError(
            source,
            second.where or None,
            f"a second aperture stop (the first is at {first.where}; a lens has exactly one)",
        )
    last = surfaces[-1]
    if last.thickness_mm < 0:
        raise RangeError(
            source,
            last.where or None,
            f"the last surface's thickness (its distance to the sensor) is {last.thickness_mm:g} mm "
            "(must be ≥ 0; 0 lets the focus place the sensor)",
        )
    for s in surfaces:
        limit = max_height_mm(s)
        if s.semi_diameter_mm > limit * (1 + 1e-12):
            if s.conic == 0:
                what = f"|radius| {abs(s.radius_mm):g} mm: a sphere ends there"
            else:
                what = (
                    f"{limit:.6g} mm, where this conic (radius {s.radius_mm:g} mm, conic {s.conic:g}) ends: "
                    "1 − (1+k)·c²·h² < 0 beyond it"
                )
            raise RangeError(
                source,
                s.where or None,
                f"semi-diameter {s.semi_diameter_mm:g} mm is larger than {what} "
                f"(the semi-diameter must be ≤ {limit:.6g} mm)",
            )
    z = lens.vertex_z_mm()
    for i in range(len(surfaces) - 1):
        _check_no_crossing(surfaces[i], z[i], surfaces[i + 1], z[i + 1], source)
    return lens


def _stop_hint(where: str) -> str:
    if where.startswith("surfaces["):
        return "stop = true"
    return "a pbrt line with radius 0, or STOP in a Zemax SURF"


def _check_numbers(s: Surface, source):
    named = [
        ("radius", s.radius_mm),
        ("thickness", s.thickness_mm),
        ("semi-diameter", s.semi_diameter_mm),
        ("conic", s.conic),
    ] + [(f"aspheric A{4 + 2 * i}", a) for i, a in enumerate(s.aspheric)]
    for what, value in named:
        if not math.isfinite(value):
            raise RangeError(source, s.where or None, f"{what} is {value} (must be a finite number)")
    if not s.semi_diameter_mm > 0:
        raise RangeError(
            source,
            s.where or None,
            f"semi-diameter is {s.semi_diameter_mm:g} mm (must be > 0: the clear aperture's radius)",
        )
    ranges = [
        ("|thickness|", abs(s.thickness_mm), 0.0, MAX_LENGTH_MM, " mm"),
        ("semi-diameter", s.semi_diameter_mm, MIN_LENGTH_MM, MAX_LENGTH_MM, " mm"),
        ("|conic|", abs(s.conic), 0.0, MAX_CONIC, ""),
    ]
    if s.radius_mm != 0:
        ranges.append(("|radius|", abs(s.radius_mm), MIN_LENGTH_MM, MAX_RADIUS_MM, " mm (0: flat)"))
    for what, value, lo, hi, unit in ranges:
        if not lo <= value <= hi:
            raise RangeError(
                source, s.where or None, f"{what} is {value:g}{unit.split(' (')[0]} (must be {lo:g}..{hi:g}{unit})"
            )


def _check_no_crossing(a: Surface, za: float, b: Surface, zb: float, source):
    h_max = min(a.semi_diameter_mm, b.semi_diameter_mm)
    h = np.linspace(0.0, h_max, CROSSING_SAMPLES)
    overlap = (za + sag_mm(a, h)) - (zb + sag_mm(b, h))
    worst = int(np.argmax(overlap))
    if overlap[worst] > CROSSING_TOLERANCE_MM:
        where_h = "on the axis" if worst == 0 else f"at height {h[worst]:.4g} mm"
        raise ConfigError(
            source,
            b.where or None,
            f"this surface crosses the one before it ({a.where}): {where_h} it lies "
            f"{overlap[worst]:.4g} mm in front of it, inside both clear apertures (surfaces must "
            "follow each other; increase the thickness before it or reduce the semi-diameters)",
        )
