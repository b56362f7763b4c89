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

Each formula is written once for numpy and Dr.Jit arrays (``xp``: :mod:`lenssim.lens.xp`); the
numpy calls are the float64 reference, the warp and the ray-space sensor run the same code in
their kernels (:func:`vignetting_factor`).
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.lens.xp import NP


def cos4_from_ray(x, y, z):
    """cos⁴θ of the ray (x, y, z) (camera frame, any length), ``(z²/(x² + y² + z²))²``; arrays of
    numpy or Dr.Jit (array-generic: only arithmetic). Even in z: a ray behind the lens plane
    (fisheye, θ > 90°) gets cos⁴ of 180° − θ (:func:`cos4_from_rays` gives 0 there)."""
    c2 = z * z / (x * x + y * y + z * z)
    return c2 * c2


def cos4_from_normalized(x, y):
    """cos⁴θ for ideal normalized coordinates (x, y) (arrays, numpy or Dr.Jit)."""
    return cos4_from_ray(x, y, 1.0)


def cos4_from_rays(rays_camera):
    """cos⁴θ for rays (..., 3) in the camera frame (any length); 0 for rays with z <= 0."""
    r = np.asarray(rays_camera, dtype=np.float64)
    with np.errstate(all="ignore"):
        return np.where(r[..., 2] > 0, cos4_from_ray(r[..., 0], r[..., 1], r[..., 2]), 0.0)


def pa_factor_r2(r2, k1, k2=0.0, k3=0.0):
    """Lensfun pa from the squared radius: 1 + k1·r² + k2·r⁴ + k3·r⁶ (array-generic)."""
    return 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))


def pa_factor(r, k1, k2=0.0, k3=0.0):
    """Lensfun pa: 1 + k1·r² + k2·r⁴ + k3·r⁶, r normalised to 1 at the image corner."""
    return pa_factor_r2(r * r, k1, k2, k3)


def pa_radius_px(size):
    """Lensfun pa's unit radius, pixels: half the diagonal between the centres of the corner pixels,
    hypot(W − 1, H − 1)/2, as Lensfun 0.3 does for a camera matching the calibration. size = (W, H)."""
    W, H = size
    return 0.5 * math.hypot(W - 1, H - 1)


def optical_factor(u, v, K, size, coeffs):
    """Lensfun pa at output pixels (u, v) (arrays, numpy or Dr.Jit): r from the principal point
    (K[0, 2], K[1, 2]) in units of :func:`pa_radius_px`; coeffs = (k1, k2, k3)."""
    K = np.asarray(K, dtype=np.float64)
    return optical_factor_at(u, v, float(K[0, 2]), float(K[1, 2]), size, coeffs)


def optical_factor_at(u, v, cx, cy, size, coeffs):
    """:func:`optical_factor` about the principal point (cx, cy) px: floats or arrays (Dr.Jit AD
    variables included, :mod:`lenssim.lens.warp_ad`), as the coefficients may be."""
    inv_r = 1.0 / pa_radius_px(size)
    du, dv = (u - cx) * inv_r, (v - cy) * inv_r
    return pa_factor_r2(du * du + dv * dv, *coeffs)


def circle_intersection_area(r1, r2, d, xp=NP):
    """Area of the intersection of two disks of radii r1, r2 (> 0) whose centres are d apart
    (arrays, numpy or Dr.Jit; numpy returns float64 arrays of the broadcast shape)."""
    if xp is NP:
        r1, r2, d = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (r1, r2, d)))
    with np.errstate(all="ignore"):
        e = xp.maximum(d, 1e-30)  # the partial-overlap formula divides by d (unused where d = 0)
        c1 = xp.clip((e * e + r1 * r1 - r2 * r2) / (2.0 * e * r1), -1.0, 1.0)
        c2 = xp.clip((e * e + r2 * r2 - r1 * r1) / (2.0 * e * r2), -1.0, 1.0)
        k = (-e + r1 + r2) * (e + r1 - r2) * (e - r1 + r2) * (e + r1 + r2)
        part = r1 * r1 * xp.acos(c1) + r2 * r2 * xp.acos(c2) - 0.5 * xp.sqrt(xp.maximum(k, 0.0))
        full = math.pi * xp.minimum(r1, r2) ** 2  # dr.minimum of two Python floats is a Python float
        return xp.where(d <= abs(r1 - r2), full, xp.where(d >= r1 + r2, 0.0, part))


def mechanical_factor(tan_theta, aperture_radius, stop_diameter, stop_distance, object_distance=math.inf, xp=NP):
    """Fraction of the thin-lens aperture disk (radius ``aperture_radius``, m) not clipped by a stop
    of diameter ``stop_diameter`` (m) at ``stop_distance`` (m, > 0) in front of the lens, for chief
    rays at field angle θ (``tan_theta``, array, numpy or Dr.Jit) from an object at
    ``object_distance`` (m)."""
    t = np.asarray(tan_theta, dtype=np.float64) if xp is NP else tan_theta
    d = stop_distance
    if math.isinf(object_distance):
        scale, shift = 1.0, d * t
    else:
        z = object_distance
        scale, shift = z / (z - d), d * z * t / (z - d)
    area = circle_intersection_area(aperture_radius, 0.5 * stop_diameter * scale, shift, xp)
    return area / (math.pi * aperture_radius**2)


def vignetting_factor(x, y, z, u, v, K, size, lens, xp=NP, aperture_radius=None, object_distance=math.inf):
    """Product of the lens's enabled vignetting factors for the chief ray (x, y, z) (camera frame;
    :func:`lenssim.lens.warp.source_rays_dr` gives it) landing on output pixel (u, v); numpy or
    Dr.Jit arrays. ``lens``: a :class:`lenssim.lens.config.LensConfig` (its ``natural``,
    ``optical`` and ``mechanical``); K: (3, 3) output intrinsics, px; size: (W, H) output px;
    aperture_radius: the thin lens's aperture radius (m), needed for mechanical vignetting;
    object_distance: m, for the stop's projection (default: infinity). Returns 1.0 (a Python
    float) when no factor is enabled. A ray-space sensor multiplies each sample's weight by it
    (mechanical vignetting is then the expected aperture fraction; clipping the aperture samples
    themselves, :meth:`lenssim.rendering.raygen.LenssimSensor.set_stop`, is the exact alternative)."""
    f = 1.0
    if lens.natural:
        f = f * cos4_from_ray(x, y, z)
    if lens.optical is not None:
        f = f * optical_factor(u, v, K, size, lens.optical)
    if lens.mechanical is not None:
        if aperture_radius is None:
            raise ValueError("mechanical vignetting needs the thin lens's aperture_radius (m)")
        m = lens.mechanical
        f = f * mechanical_factor(
            xp.sqrt(x * x + y * y) / z,
            float(aperture_radius),
            m.stop_diameter,
            m.stop_distance,
            float(object_distance),
            xp,
        )
    return f
