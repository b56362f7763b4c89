"""The equirectangular (longitude/latitude) camera: the sphere of directions, or a window of it,
mapped linearly onto the image, as 360° cameras and environment maps store it. It has no K.

Frames and units: rays in the OpenCV camera frame (x right, y down, z forward; any length, not
zero); angles in radians; pixels in OpenCV's convention (the centre of pixel (0, 0) at (0, 0)).

A ray's longitude and latitude (radians)::

    lon = atan2(x, z)              in [−π, π]: 0 straight ahead (+z), +π/2 to the right (+x)
    lat = atan2(−y, √(x² + z²))    in [−π/2, π/2]: +π/2 straight up (−y)

and its pixel, for the window lon ∈ [lon_lo, lon_hi], lat ∈ [lat_lo, lat_hi] on a W × H image::

    u = (lon − lon_lo)/(lon_hi − lon_lo)·W − ½
    v = (lat_hi − lat)/(lat_hi − lat_lo)·H − ½

so the full sphere (lon ∈ [−π, π], lat ∈ [−π/2, π/2]) has u = (lon/2π + ½)·W − ½ and
v = (½ − lat/π)·H − ½: +z at the image centre ((W − 1)/2, (H − 1)/2), +x at u = 3W/4 − ½, up
(−y) at the top edge v = −½, and the seam lon = ±π on the left and right edges (u = −½, W − ½).
The inverse: lon = lon_lo + (u + ½)/W·(lon_hi − lon_lo), lat = lat_hi − (v + ½)/H·(lat_hi − lat_lo),
direction (cos lat·sin lon, −sin lat, cos lat·cos lon) (unit length).

A ray outside the window has no pixel and a pixel outside the image ([−½, W − ½] × [−½, H − ½])
has no ray: NaN rows, both ways. The same formulas run on Dr.Jit in the rendering kernel
(:mod:`lenssim.rendering.raygen`), where a film sample (x, y) ∈ [0, 1)² is (u + ½)/W, (v + ½)/H.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

#: The full sphere (radians): longitude [−π, π], latitude [−π/2, π/2].
FULL_LONGITUDE = (-math.pi, math.pi)
FULL_LATITUDE = (-0.5 * math.pi, 0.5 * math.pi)

#: Words for the truth's camera entry.
CONVENTION = (
    "equirectangular: no K, no P; a ray (x, y, z) in the camera frame (OpenCV: x right, y down, z forward) "
    "has longitude lon = atan2(x, z) and latitude lat = atan2(-y, sqrt(x² + z²)); its pixel is "
    "u = (lon - lon_lo)/(lon_hi - lon_lo)·W - 1/2, v = (lat_hi - lat)/(lat_hi - lat_lo)·H - 1/2 "
    "(full sphere: u = (lon/2π + 1/2)·W - 1/2, v = (1/2 - lat/π)·H - 1/2); inverse: direction "
    "(cos lat·sin lon, -sin lat, cos lat·cos lon); rays outside the window have no pixel"
)


def check_window(lon_range: tuple[float, float], lat_range: tuple[float, float]) -> None:
    """Raise ValueError unless −π ≤ lon_lo < lon_hi ≤ π and −π/2 ≤ lat_lo < lat_hi ≤ π/2 (radians)."""
    (lon_lo, lon_hi), (lat_lo, lat_hi) = lon_range, lat_range
    if not (-math.pi <= lon_lo < lon_hi <= math.pi):
        raise ValueError(f"longitude range must satisfy -π <= lo < hi <= π (got [{lon_lo:g}, {lon_hi:g}] rad)")
    if not (-0.5 * math.pi <= lat_lo < lat_hi <= 0.5 * math.pi):
        raise ValueError(f"latitude range must satisfy -π/2 <= lo < hi <= π/2 (got [{lat_lo:g}, {lat_hi:g}] rad)")


def longitude_latitude(rays_camera: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(lon, lat) in radians, each (N,), of rays (N, 3) in the camera frame (OpenCV; any length;
    a zero ray gives lon = lat = 0)."""
    rays = np.asarray(rays_camera, np.float64).reshape(-1, 3)
    x, y, z = rays[:, 0], rays[:, 1], rays[:, 2]
    return np.arctan2(x, z), np.arctan2(-y, np.hypot(x, z))


def pixels_from_rays(
    rays_camera: ArrayLike,
    size: tuple[int, int],
    lon_range: tuple[float, float] = FULL_LONGITUDE,
    lat_range: tuple[float, float] = FULL_LATITUDE,
) -> np.ndarray:
    """Pixels (N, 2), OpenCV convention, float64, of rays (N, 3) in the camera frame.

    rays_camera: directions, camera frame (x right, y down, z forward), any length > 0.
    size: (W, H) in pixels. lon_range, lat_range: the window (radians, lo < hi; default the full
    sphere). A ray outside the window (or not finite) gives a NaN row.
    """
    width, height = size
    (lon_lo, lon_hi), (lat_lo, lat_hi) = lon_range, lat_range
    lon, lat = longitude_latitude(rays_camera)
    u = (lon - lon_lo) / (lon_hi - lon_lo) * width - 0.5
    v = (lat_hi - lat) / (lat_hi - lat_lo) * height - 0.5
    inside = (lon >= lon_lo) & (lon <= lon_hi) & (lat >= lat_lo) & (lat <= lat_hi)
    out = np.stack([u, v], axis=-1)
    out[~inside] = np.nan
    return out


def rays_from_pixels(
    pixels: ArrayLike,
    size: tuple[int, int],
    lon_range: tuple[float, float] = FULL_LONGITUDE,
    lat_range: tuple[float, float] = FULL_LATITUDE,
) -> np.ndarray:
    """Unit rays (N, 3), camera frame (OpenCV: x right, y down, z forward), float64, of pixels
    (N, 2) (OpenCV convention: the centre of pixel (0, 0) at (0, 0)).

    size: (W, H) in pixels. lon_range, lat_range: the window (radians; default the full sphere).
    A pixel outside the image, [−½, W − ½] × [−½, H − ½] (or not finite), gives a NaN row.
    """
    width, height = size
    (lon_lo, lon_hi), (lat_lo, lat_hi) = lon_range, lat_range
    uv = np.asarray(pixels, np.float64).reshape(-1, 2)
    su, sv = (uv[:, 0] + 0.5) / width, (uv[:, 1] + 0.5) / height  # the film fractions in [0, 1]
    lon = lon_lo + su * (lon_hi - lon_lo)
    lat = lat_hi - sv * (lat_hi - lat_lo)
    cos_lat = np.cos(lat)
    rays = np.stack([cos_lat * np.sin(lon), -np.sin(lat), cos_lat * np.cos(lon)], axis=-1)
    inside = (su >= 0.0) & (su <= 1.0) & (sv >= 0.0) & (sv <= 1.0)
    rays[~inside] = np.nan
    return rays
