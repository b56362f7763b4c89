"""Where light leaves the rear element towards the sensor: exit-pupil bounds and radiometry.

Rays are sampled from a sensor point towards points of the *sampling plane*, the plane
z = z_rear through the last surface's vertex (any plane between the lens and the sensor would
do; it only parametrises directions). After pbrt-v4's realistic camera (Pharr, Jakob &
Humphreys, *Physically Based Rendering*, 4th ed., §5.3.3), the points of that plane whose rays
pass the whole lens are bounded once per radial sensor position: the sensor radius is cut into
``BINS`` bins; for each, a dense grid over a square 1.5× the rear semi-diameter is traced from
sensor points on the +x axis inside the bin, and the box of the grid points that pass (grown by
one grid cell) is kept. A sensor point at angle φ uses its bin's box rotated by φ (the lens is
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
    """Whether the ray from the sensor point (film_x, 0, sensor_z) (film_x: scalar or (m,) array)
    to each grid point (gx, gy) of the sampling plane passes the lens; (m·len(gx),) booleans."""
    z_plane = sampling_plane_z(prescription)
    fx = np.repeat(np.atleast_1d(np.asarray(film_x, np.float64)), len(gx))
    gx_all, gy_all = np.tile(gx, len(fx) // len(gx)), np.tile(gy, len(fx) // len(gx))
    n = len(fx)
    origins = np.column_stack([fx, np.zeros(n), np.full(n, sensor_z)])
    directions = np.column_stack([gx_all - fx, gy_all, np.full(n, z_plane - sensor_z)])
    return trace_bundle(prescription, wavelength_nm, origins, directions, backward=True, stop_radius=stop_radius)


def exit_pupil_bounds(prescription: Prescription, sensor_z_mm: float, film_radius_mm: float, wavelengths_nm,
                      stop_radius_mm: float) -> np.ndarray:
    """(BINS, 4) boxes (x_min, x_max, y_min, y_max) on the sampling plane, mm, for sensor points
    on the +x axis of the lens frame, bin i covering radii [i, i+1]·film_radius_mm/BINS; the
    union over ``wavelengths_nm``. An empty box (no ray passes) is (0, 0, 0, 0)."""
    gx, gy, step = _grid(prescription, GRID)
    edges = np.linspace(0.0, film_radius_mm, BINS + 1)
    radii = np.concatenate([np.linspace(edges[i], edges[i + 1], POINTS_PER_BIN) for i in range(BINS)])
    hit = np.zeros(len(radii) * len(gx), bool)
    for w in wavelengths_nm:
        hit |= _passing(prescription, w, sensor_z_mm, radii, gx, gy, stop_radius_mm)
    hit = hit.reshape(BINS, POINTS_PER_BIN, len(gx)).any(axis=1)
    out = np.zeros((BINS, 4))
    for i in range(BINS):
        if hit[i].any():
            xs, ys = gx[hit[i]], gy[hit[i]]
            out[i] = (xs.min() - step, xs.max() + step, ys.min() - step, ys.max() + step)
    return out


def irradiance_factor(prescription: Prescription, sensor_z_mm: float, film_r_mm: float, wavelength_nm: float,
                      stop_radius_mm: float, grid: int = 256) -> float:
    """G(r) = ∫ cos⁴θ/Δz² dA over the passing points (sr, the projected solid angle of the exit
    pupil seen from the sensor point at radius ``film_r_mm`` on the x axis); midpoint rule on a
    ``grid``² lattice over the sampling square."""
    gx, gy, step = _grid(prescription, grid)
    alive = _passing(prescription, wavelength_nm, sensor_z_mm, film_r_mm, gx, gy, stop_radius_mm)
    dz = sensor_z_mm - sampling_plane_z(prescription)
    rho2 = (gx - film_r_mm) ** 2 + gy ** 2
    cos4 = (dz * dz / (rho2 + dz * dz)) ** 2
    return float(np.sum(np.where(alive, cos4, 0.0)) * step * step / (dz * dz))


def working_f_number(axial_factor: float) -> float:
    """N_w = 1/(2·sin U′) = √(π/(4·G₀)) from the on-axis projected solid angle G₀ (sr)."""
    return math.sqrt(math.pi / (4.0 * axial_factor)) if axial_factor > 0 else math.inf
