"""How far beyond the frame a diffraction stage must render: the PSF's energy beyond a straight edge.

A pixel at the frame's edge receives light from the scene beyond the edge. An image rendered
with a margin of width d around the frame holds all of that light except what comes from beyond
d: for a uniform scene, the fraction of the PSF's energy that lies beyond a straight edge at
distance d from its centre — the tail of the edge-spread function (ESF),

    T(d) = ∫_d^∞ L(x) dx,        L(x) = ∫ PSF(x, y) dy   (the line-spread function, LSF)

(Smith, *Modern Optical Engineering*, 4th ed., §11.8–11.9: the LSF is the PSF integrated along the
edge, the ESF its integral). The LSF's Fourier transform is the OTF's section through the origin
normal to the edge, M(ν) = OTF(ν, 0) (the projection-slice theorem: Bracewell, *The Fourier
Transform and Its Applications*, 3rd ed., ch. 13), so for a real, even section with support ν_c

    T(d) = 1/2 − (1/π) ∫_0^{ν_c} M(ν) sin(2πνd)/ν dν.

:func:`edge_energy` evaluates it as 1/2 − Si(2πdν_c)/π − (1/π) ∫_0^{ν_c} g(ν) sin(2πνd) dν with
g = (M − 1)/ν, bounded and as smooth as M; the integral of the piecewise-linear g against the sine
is exact on each segment (a Filon rule), so any d costs the same.

The tail falls only as 1/d. A pupil with a sharp edge has an OTF with a kink at ν = 0 (shifting the
pupil against itself loses overlap in proportion to the shift), M(ν) ≈ 1 − |M′(0)|·|ν|, whose
transform gives L(x) → |M′(0)|/(2π²x²) and T(d) → |M′(0)|/(2π² d) (:func:`edge_energy_asymptote`).
For the circle M′(0) = −4λN/π (the derivative of (2/π)(φ − cos φ sin φ) at φ = π/2, Goodman
§6.3), so T(d) → 2λN/(π³ d): 1e-4 at d = 645 λN (T is within 0.5 % of it beyond 5 λN and within
1e-5 relative at 645 λN), checked in tests/diffraction against the Airy pattern integrated over a
half-plane. The Fresnel pattern of a finite pinhole has the same kink (the defocus phase of its
pupil adds nothing to the overlap's first order), so the same far tail beyond its geometric
shadow.

:func:`margin_distance` is the smallest d beyond which T stays ≤ ε. Units: metres on the sensor,
cycles/m.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Samples of the OTF section over [0, ν_c] for :func:`edge_energy` (piecewise linear between).
SECTION_SAMPLES = 4096
#: d values evaluated at once (the sine matrix is chunk × SECTION_SAMPLES).
CHUNK = 128


class Section:
    """The OTF's section normal to an edge, sampled on [0, ν_c]: ``M(ν)`` (a callable on
    ν ≥ 0, cycles/m, real; M(0) = 1) and its support ``support`` (cycles/m, M = 0 beyond).
    ``samples``: how many (at least :data:`SECTION_SAMPLES`; more for an oscillating OTF)."""

    def __init__(self, section, support: float, samples: int = SECTION_SAMPLES):
        self.support = float(support)
        nu = np.linspace(0.0, self.support, int(max(samples, 16)) + 1)
        m = np.real(np.asarray(section(nu), np.float64)).ravel()
        m = m / m[0] if m[0] > 0 else m
        g = np.empty_like(nu)
        g[1:] = (m[1:] - 1.0) / nu[1:]
        g[0] = 2.0 * g[1] - g[2]  # g(0) = M′(0), linear from the first samples
        self.nu, self.g = nu, g

    @property
    def slope(self) -> float:
        """|M′(0)| (m): the OTF's kink at the origin."""
        return abs(float(self.g[0]))


def edge_energy(section: Section, distance_m) -> np.ndarray:
    """T(d): the fraction of the PSF's energy beyond a straight edge at ``distance_m`` (m, ≥ 0,
    any shape) from its centre, normal to the section's direction (module docstring). T(0) = 1/2."""
    from scipy.special import sici

    d = np.abs(np.asarray(distance_m, np.float64))
    flat = d.ravel()
    out = np.empty(flat.shape)
    a, b = section.nu[:-1], section.nu[1:]
    ga, gb = section.g[:-1], section.g[1:]
    slope = (gb - ga) / (b - a)
    intercept = ga - slope * a
    for start in range(0, flat.size, CHUNK):
        k = 2.0 * math.pi * flat[start : start + CHUNK]
        zero = k == 0.0
        k = np.where(zero, 1.0, k)[:, None]
        ca, cb, sa, sb = np.cos(k * a), np.cos(k * b), np.sin(k * a), np.sin(k * b)
        # ∫_a^b (intercept + slope ν) sin(kν) dν, exactly, per segment
        seg = intercept * (ca - cb) / k + slope * ((a * ca - b * cb) / k + (sb - sa) / (k * k))
        integral = seg.sum(axis=1)
        si = sici(k[:, 0] * section.support)[0]
        t = 0.5 - si / math.pi - integral / math.pi
        out[start : start + CHUNK] = np.where(zero, 0.5, t)
    return out.reshape(d.shape)


def edge_energy_asymptote(section: Section, distance_m):
    """|M′(0)|/(2π² d): the far tail of :func:`edge_energy` (the circle's: 2λN/(π³ d))."""
    return section.slope / (2.0 * math.pi**2 * np.asarray(distance_m, np.float64))


def circle_edge_energy_asymptote(wavelength_m, f_number, distance_m):
    """2λN/(π³ d): the far tail of the Airy pattern's energy beyond a straight edge at d (m)."""
    return 2.0 * np.asarray(wavelength_m) * np.asarray(f_number) / (math.pi**3 * np.asarray(distance_m))


#: At most this many search steps in :func:`margin_distance` (a PSF whose extent is many of its
#: ringing periods, e.g. a large pinhole's shadow, is searched on a coarser step).
MAX_SEARCH_STEPS = 20000


def margin_distance(section: Section, energy: float, reach_m: float = 0.0, limit_m: float = math.inf) -> float:
    """The smallest d (m) such that :func:`edge_energy` ≤ ``energy`` at every d′ ≥ d: searched on
    steps of 1/(2ν_c) (half the finest ringing period; coarser where that would be more than
    :data:`MAX_SEARCH_STEPS`) around the asymptote's d = |M′(0)|/(2π²ε), from below it to past
    ``reach_m`` (a PSF's geometric extent, e.g. a pinhole's shadow radius) plus the asymptote's d;
    beyond the search the tail is the asymptote's, which falls. ``limit_m``: search no further;
    where the tail is still above ``energy`` there, ``limit_m`` is returned (:func:`plan_margin`
    then reports what it leaves out)."""
    eps = float(energy)
    d_a = section.slope / (2.0 * math.pi**2 * eps)
    hi = min(1.1 * d_a + float(reach_m) + 4.0 / section.support, float(limit_m))
    if float(edge_energy(section, hi)) > eps:
        if hi >= limit_m:
            return float(limit_m)
        while float(edge_energy(section, hi)) > eps and hi < limit_m:
            hi = min(1.5 * hi, float(limit_m))
        if hi >= limit_m and float(edge_energy(section, hi)) > eps:
            return float(limit_m)
    step = 0.5 / section.support
    lo = min(0.9 * d_a, hi)
    while lo > step and float(edge_energy(section, lo)) <= eps:  # the last crossing lies lower
        lo *= 0.5
    lo = max(0.0, lo - step)
    step = max(step, (hi - lo) / MAX_SEARCH_STEPS)
    grid = np.append(np.arange(lo, hi, step), hi)
    above = np.nonzero(edge_energy(section, grid) > eps)[0]
    if above.size == 0:
        return float(grid[0])
    i = int(above[-1])
    # the crossing between grid[i] (above) and grid[i + 1] (at or below), by bisection
    a, b = float(grid[i]), float(grid[min(i + 1, grid.size - 1)])
    for _ in range(40):
        mid = 0.5 * (a + b)
        if float(edge_energy(section, mid)) > eps:
            a = mid
        else:
            b = mid
    return b


def capped_distance(frame_px, pitch_m, max_area: float) -> float:
    """The margin d (m, the same on every side) at which the rendered area, (W + 2d/p_x)·(H + 2d/p_y)
    px, is ``max_area`` times the frame's W·H (``frame_px`` = (W, H), ``pitch_m`` = (p_x, p_y))."""
    w, h = (float(v) for v in frame_px)
    a, b = 4.0 / (pitch_m[0] * pitch_m[1]), 2.0 * (w / pitch_m[1] + h / pitch_m[0])
    c = w * h * (1.0 - float(max_area))
    return (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)


@dataclasses.dataclass(frozen=True)
class MarginPlan:
    """The margin a stage renders: ``distance_m`` (x, y) on the sensor beyond the left/right and
    the top/bottom edges; ``left_out`` (x, y): the fraction of the PSF's energy beyond a straight
    edge at that distance (:func:`edge_energy`: what a uniform scene's edge pixel misses);
    ``capped``: the rendered area's cap cut it (``left_out`` then above the energy asked)."""

    distance_m: tuple
    left_out: tuple
    capped: bool


def plan_margin(sections, energy: float, frame_px, pitch_m, max_area: float, reach_m: float = 0.0) -> MarginPlan:
    """The :class:`MarginPlan` of a PSF whose OTF sections normal to the frame's vertical and
    horizontal edges are ``sections`` = (x sections, y sections) (one :class:`Section` per channel
    each; the widest channel sets the margin): each side's :func:`margin_distance` for ``energy``,
    cut where the rendered area would exceed ``max_area`` × the frame's (:func:`capped_distance`).
    ``frame_px`` = (W, H) px, ``pitch_m`` = (p_x, p_y) m, ``reach_m``: the PSF's geometric extent."""
    limit = capped_distance(frame_px, pitch_m, max_area)
    distances, left = [], []
    for axis_sections in sections:
        d = max(margin_distance(s, energy, reach_m, limit) for s in axis_sections)
        distances.append(d)
        left.append(max(float(edge_energy(s, d)) for s in axis_sections))
    capped = any(t > energy * (1.0 + 1e-6) for t in left)
    return MarginPlan(tuple(distances), tuple(left), capped)
