"""Thin-lens optics (Gaussian lens formula), pure functions in SI units.

References: the thin-lens equation 1/f = 1/z + 1/z' (Hecht, *Optics*, 5th ed., §5.2.3); circle of
confusion from similar triangles
(e.g. Ray, *Applied Photographic Optics*, 3rd ed., ch. 15).
Distances are positive metres measured from the lens along the optical axis.
"""

from __future__ import annotations

import numpy as np


def sensor_distance(focal_length_m, focus_distance_m):
    """Image distance z' = f·z_f / (z_f − f) at which an object at z_f is in focus.

    focal_length_m: f > 0. focus_distance_m: z_f > f (z_f = inf gives z' = f).
    """
    f = np.asarray(focal_length_m, dtype=np.float64)
    z = np.asarray(focus_distance_m, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(np.isinf(z), f, sensor_distance_of(f, z))
    return out if out.shape else float(out)


def sensor_distance_of(focal_length_m, focus_distance_m):
    """:func:`sensor_distance` for a finite focus distance, arithmetic only: floats or arrays of
    numpy or Dr.Jit (AD arrays included)."""
    return focal_length_m * focus_distance_m / (focus_distance_m - focal_length_m)


def aperture_diameter(focal_length_m, f_number):
    """Entrance-pupil diameter A = f / N (metres)."""
    return float(focal_length_m) / float(f_number)


def circle_of_confusion(depth_m, focal_length_m, f_number, focus_distance_m):
    """Blur-disk diameter on the sensor (metres) of a point at depth z.

    c = A·f·|z − z_f| / (z·(z_f − f)), A = f/N. Valid for z > 0, z_f > f; depth may be an
    array. Equivalently A·z'·|z − z_f| / (z·z_f).
    """
    z = np.asarray(depth_m, dtype=np.float64)
    f = float(focal_length_m)
    a = f / float(f_number)
    zf = float(focus_distance_m)
    out = a * f * np.abs(z - zf) / (z * (zf - f))
    return out if out.shape else float(out)


def blur_radius_px(depth_m, aperture_radius_m, focus_distance_m, fx_px):
    """Signed radius (px) of the disk over which lenssim's thin lens spreads a point at depth z:
    r = a·fx·(1/z − 1/z_f), a the aperture radius (m), z_f the focus distance (m), fx (px).

    The camera's rays through a pixel at normalised (x, y) meet at the focus point (x·z_f, y·z_f,
    z_f) from every point s of the aperture disk (:mod:`lenssim.rendering.raygen`); the point P at
    depth z is then seen at P/z − s·(1/z − 1/z_f), a disk of radius a·|1/z − 1/z_f| in normalised
    units about its pinhole image. Its diameter 2|r| is :func:`circle_of_confusion` over the
    pixel pitch when fx = z'/pitch. The sign says which way round: > 0 behind the focus plane.
    Floats or arrays (numpy, Dr.Jit AD arrays: only arithmetic)."""
    return aperture_radius_m * fx_px * (1.0 / depth_m - 1.0 / focus_distance_m)


def magnification(focal_length_m, focus_distance_m):
    """Lateral magnification |m| = z'/z_f = f/(z_f − f) of a thin lens focused at z_f."""
    f, zf = float(focal_length_m), float(focus_distance_m)
    return 0.0 if np.isinf(zf) else f / (zf - f)
