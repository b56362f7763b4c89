"""Vignetting: natural (cos⁴), optical (Lensfun ``pa``), mechanical (a stop clipping the aperture).

All three are multiplicative factors on the image irradiance, each a pure function:

* natural: cos⁴θ of the chief-ray angle θ. The chief ray through an output pixel is the *undistorted*
  ray of that pixel (the true geometry, distortion included): cos θ = 1/√(1 + x² + y²) for ideal
  normalized (x, y), or the z component of the unit ray for the fisheye.
* optical, Lensfun's ``pa`` model (``lfLensCalibVignetting``): C_d = C_s·(1 + k1·r² + k2·r⁴ + k3·r⁶),
  r measured in the recorded image from the principal point, normalised so that r = 1 at the image
  corner (half the diagonal). Lensfun centres on the image centre; lenssim on (cx, cy).
* mechanical: a circular stop of diameter D_s at distance d in front of the thin lens (aperture radius
  a). The bundle from an object point at field angle θ and distance z reaches the lens plane through
  the stop's projection: a disk of radius R_s·z/(z − d), centre offset d·z·tanθ/(z − d) (→ R_s and
  d·tanθ for z → ∞). The unvignetted fraction is the circle–circle intersection area over π a².
"""

from __future__ import annotations

import math

import numpy as np


def cos4_from_normalized(x, y):
    """cos⁴θ for ideal normalized coordinates (x, y) (arrays, numpy or Dr.Jit)."""
    c2 = 1.0 / (1.0 + x * x + y * y)
    return c2 * c2


def cos4_from_rays(rays_camera):
    """cos⁴θ for rays (..., 3) in the camera frame (any length)."""
    r = np.asarray(rays_camera, dtype=np.float64)
    c = r[..., 2] / np.linalg.norm(r, axis=-1)
    return np.where(c > 0, c ** 4, 0.0)


def pa_factor(r, k1, k2=0.0, k3=0.0):
    """Lensfun pa: 1 + k1·r² + k2·r⁴ + k3·r⁶, r normalised to 1 at the image corner."""
    r2 = r * r
    return 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))


def pa_radius_px(K, size):
    """Lensfun pa's unit radius, pixels: half the image diagonal."""
    W, H = size
    return 0.5 * math.hypot(W, H)


def circle_intersection_area(r1, r2, d):
    """Area of the intersection of two disks of radii r1, r2 whose centres are d apart (arrays ok)."""
    r1, r2, d = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (r1, r2, d)))
    out = np.zeros(r1.shape)
    rmin = np.minimum(r1, r2)
    inner = d <= np.abs(r1 - r2)
    out[inner] = np.pi * rmin[inner] ** 2
    part = ~inner & (d < r1 + r2)
    if np.any(part):
        a, b, e = r1[part], r2[part], d[part]
        c1 = np.clip((e * e + a * a - b * b) / (2 * e * a), -1, 1)
        c2 = np.clip((e * e + b * b - a * a) / (2 * e * b), -1, 1)
        k = (-e + a + b) * (e + a - b) * (e - a + b) * (e + a + b)
        out[part] = a * a * np.arccos(c1) + b * b * np.arccos(c2) - 0.5 * np.sqrt(np.maximum(k, 0))
    return out


def mechanical_factor(tan_theta, aperture_radius, stop_diameter, stop_distance, object_distance=math.inf):
    """Fraction of the thin-lens aperture disk (radius ``aperture_radius``, m) not clipped by a stop
    of diameter ``stop_diameter`` (m) at ``stop_distance`` (m, > 0) in front of the lens, for chief
    rays at field angle θ (``tan_theta``, array) from an object at ``object_distance`` (m)."""
    t = np.asarray(tan_theta, dtype=np.float64)
    d = stop_distance
    if math.isinf(object_distance):
        scale, shift = 1.0, d * t
    else:
        z = object_distance
        scale, shift = z / (z - d), d * z * t / (z - d)
    area = circle_intersection_area(aperture_radius, 0.5 * stop_diameter * scale, shift)
    return area / (math.pi * aperture_radius ** 2)
