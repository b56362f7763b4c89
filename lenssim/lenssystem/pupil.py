"""Where light leaves the rear element towards the sensor: exit-pupil bounds and radiometry.

Rays are sampled from a sensor point towards points of the *sampling plane*, the plane
z = z_rear through the last surface's vertex (any plane between the lens and the sensor would
do; it only parametrises directions). After pbrt-v4's realistic camera (Pharr, Jakob &
Humphreys, *Physically Based Rendering*, 4th ed., §5.3.3), the points of that plane whose rays
pass the whole lens are bounded once per radial sensor position: the sensor radius is cut into
``BINS`` bins; for each, a dense grid over a square 1.5× the rear semi-diameter is traced from
sensor points on the +x axis inside the bin, and the box of the grid points that pass (grown by
one grid cell) is kept; a second grid over that box tightens it (lenssim's addition: the
margin of one coarse cell would waste half the samples of a small stop). A sensor point at angle
φ uses its bin's box rotated by φ (the lens is
rotationally symmetric). A polygonal stop is bounded by its circumscribed disk, which contains
it at every rotation.

Radiometry (Kingslake & Johnson, *Lens Design Fundamentals*, §6.5; pbrt-v4 §5.4.1): with the
sampling plane a distance Δz from the sensor, a plane element dA seen from the sensor point at
angle θ to the axis subtends a projected solid angle cos⁴θ·dA/Δz², so the irradiance is
E = ∫ L·cos⁴θ/Δz² dA over the points whose rays pass. On the axis E₀ = L·G₀ with
G₀ = π·sin²U′ = π/(4·N_w²) (N_w the working f-number, n′ = 1). lenssim's film records
E/G₀, scene radiance times the relative illumination E/E₀ (1 on the axis); the sensor model's
camera equation with N_w then gives the electrons of the real lens.

Units: mm, nm; lens frame (:mod:`lenssim.lenssystem`).
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.lenssystem.prescription import Prescription
from lenssim.lenssystem.trace import trace_bundle

#: The bounds reach this much beyond the sensor's farthest corner (a sample at the very corner).
FILM_MARGIN = 1.001

#: Radial bins of the exit-pupil bounds, and the grid traced per bin and sensor point.
BINS = 64
GRID = 48
POINTS_PER_BIN = 3


def sampling_plane_z(prescription: Prescription) -> float:
    """z of the sampling plane: the last surface's vertex (mm)."""
    return prescription.vertex_z_mm()[-1]


def _grid(prescription: Prescription, n: int):
    half = 1.5 * prescription.surfaces[-1].semi_diameter_mm
    step = 2.0 * half / n
    c = -half + step * (np.arange(n) + 0.5)
    gx, gy = np.meshgrid(c, c, indexing="xy")
    return gx.ravel(), gy.ravel(), step


def _passing(prescription, wavelength_nm, sensor_z, film_x, gx, gy, stop_radius):
    """Whether the ray from the sensor point (film_x, 0, sensor_z) to the sampling-plane point
    (gx, gy) passes the lens; film_x, gx, gy: arrays of one shape (or film_x a scalar)."""
    z_plane = sampling_plane_z(prescription)
    gx, gy = np.ravel(gx), np.ravel(gy)
    fx = np.broadcast_to(np.ravel(film_x), gx.shape) if np.ndim(film_x) else np.full(gx.shape, float(film_x))
    n = len(gx)
    origins = np.column_stack([fx, np.zeros(n), np.full(n, sensor_z)])
    directions = np.column_stack([gx - fx, gy, np.full(n, z_plane - sensor_z)])
    return trace_bundle(prescription, wavelength_nm, origins, directions, backward=True, stop_radius=stop_radius)


def _bin_boxes(prescription, wavelengths_nm, sensor_z, radii, lo_x, hi_x, lo_y, hi_y, stop_radius):
    """Per bin: the box of the passing points of a GRID² lattice over [lo, hi] (per-bin arrays),
    traced from POINTS_PER_BIN sensor radii (``radii``: (BINS, POINTS_PER_BIN)), grown by one
    lattice cell; NaN where nothing passes."""
    k = (np.arange(GRID) + 0.5) / GRID
    step_x, step_y = (hi_x - lo_x) / GRID, (hi_y - lo_y) / GRID
    gx = lo_x[:, None, None] + (hi_x - lo_x)[:, None, None] * k[None, None, :]  # (B, 1, G) along x
    gy = lo_y[:, None, None] + (hi_y - lo_y)[:, None, None] * k[None, :, None]  # (B, G, 1) along y
    gx, gy = np.broadcast_arrays(gx, gy)  # (B, G, G)
    shape = (len(radii), POINTS_PER_BIN, GRID, GRID)
    film = np.broadcast_to(radii[:, :, None, None], shape)
    gxx = np.broadcast_to(gx[:, None], shape)
    gyy = np.broadcast_to(gy[:, None], shape)
    hit = np.zeros(shape, bool).ravel()
    for w in wavelengths_nm:
        hit |= _passing(prescription, w, sensor_z, film, gxx, gyy, stop_radius)
    hit = hit.reshape(shape).any(axis=1)  # (B, G, G)
    out = np.full((len(radii), 4), np.nan)
    for i in range(len(radii)):
        if hit[i].any():
            xs, ys = gx[i][hit[i]], gy[i][hit[i]]
            out[i] = (xs.min() - step_x[i], xs.max() + step_x[i], ys.min() - step_y[i], ys.max() + step_y[i])
    return out


def exit_pupil_bounds(
    prescription: Prescription, sensor_z_mm: float, film_radius_mm: float, wavelengths_nm, stop_radius_mm: float
) -> np.ndarray:
    """(BINS, 4) boxes (x_min, x_max, y_min, y_max) on the sampling plane, mm, for sensor points
    on the +x axis of the lens frame, bin i covering radii [i, i+1]·film_radius_mm/BINS; the
    union over ``wavelengths_nm``. Two passes: a GRID² lattice over the square 1.5× the rear
    semi-diameter finds each bin's box, a second GRID² lattice over that box (grown by one
    coarse cell) tightens it to one fine cell. An empty box (no ray passes) is (0, 0, 0, 0)."""
    edges = np.linspace(0.0, film_radius_mm, BINS + 1)
    radii = np.stack([np.linspace(edges[i], edges[i + 1], POINTS_PER_BIN) for i in range(BINS)])
    half = 1.5 * prescription.surfaces[-1].semi_diameter_mm
    full = np.full(BINS, half)
    coarse = _bin_boxes(prescription, wavelengths_nm, sensor_z_mm, radii, -full, full, -full, full, stop_radius_mm)
    found = np.isfinite(coarse[:, 0])
    out = np.zeros((BINS, 4))
    if found.any():
        c = coarse[found]
        fine = _bin_boxes(
            prescription, wavelengths_nm, sensor_z_mm, radii[found], c[:, 0], c[:, 1], c[:, 2], c[:, 3], stop_radius_mm
        )
        fine = np.where(np.isfinite(fine), fine, c)
        out[found] = fine
    return out


def irradiance_factor(
    prescription: Prescription,
    sensor_z_mm: float,
    film_r_mm: float,
    wavelength_nm: float,
    stop_radius_mm: float,
    grid: int = 1024,
) -> float:
    """G(r) = ∫ cos⁴θ/Δz² dA over the passing points (sr, the projected solid angle of the exit
    pupil seen from the sensor point at radius ``film_r_mm`` on the x axis); midpoint rule on a
    ``grid``² lattice over the sampling square (1024²: within 2e-4 of the area of a 9 mm pupil)."""
    gx, gy, step = _grid(prescription, grid)
    alive = _passing(prescription, wavelength_nm, sensor_z_mm, film_r_mm, gx, gy, stop_radius_mm)
    dz = sensor_z_mm - sampling_plane_z(prescription)
    rho2 = (gx - film_r_mm) ** 2 + gy**2
    cos4 = (dz * dz / (rho2 + dz * dz)) ** 2
    return float(np.sum(np.where(alive, cos4, 0.0)) * step * step / (dz * dz))


def working_f_number(axial_factor: float) -> float:
    """N_w = 1/(2·sin U′) = √(π/(4·G₀)) from the on-axis projected solid angle G₀ (sr)."""
    return math.sqrt(math.pi / (4.0 * axial_factor)) if axial_factor > 0 else math.inf
