"""Chromatic aberration: lateral (Lensfun TCA ``poly3``) and axial (a thin singlet's dispersion).

Lateral CA, Lensfun's TCA ``poly3`` model (``lfLensCalibTCA``; documented in Lensfun's
"lens calibration" pages): for the red and blue channels relative to green,

    r_c = r · (v_c + c_c·r + b_c·r²)                       (c = red, blue; green: v = 1, c = b = 0)

where r is the green channel's (distorted) radius and r_c the channel's radius in the recorded
image, both measured from the principal point and normalised like Lensfun's distortion (r = 1 at
half the shorter image side). The composition per channel is therefore
pixel_c = TCA_c(distortion(ideal)), and the warp inverts it as distortion⁻¹(TCA_c⁻¹(pixel)).

Axial CA from the glass (a thin singlet of index n(λ)):

* Dispersion, two-term Cauchy equation n(λ) = A + B/λ², fitted to the catalogue values n_d
  (587.56 nm, helium d line) and the Abbe number V_d = (n_d − 1)/(n_F − n_C) with F = 486.13 nm and
  C = 656.27 nm (hydrogen lines):  B = (n_d − 1) / (V_d · (λ_F⁻² − λ_C⁻²)),  A = n_d − B/λ_d².
  (Cauchy's equation and the Abbe number: Hecht, *Optics*, 5th ed., §3.5.1 and §6.3.2; the two-term
  fit reproduces n_F − n_C exactly and n(λ) of N-BK7 to ~1e-4 over 450–650 nm.)
* Lensmaker's relation: 1/f = (n − 1)(1/R1 − 1/R2), so for a fixed shape f(λ) = f_d·(n_d − 1)/(n(λ) − 1),
  f_d being the catalogue (d-line) focal length given in the scene.
* A camera focuses once: the sensor sits at z' = f_ref·z_f/(z_f − f_ref) (f_ref: the focus channel's
  focal length, z_f: focus distance). For channel c at that fixed z': its in-focus object distance is
  z_c = f_c·z'/(z' − f_c) (infinite, i.e. "beyond infinity", when z' ≤ f_c); the magnification of its
  in-focus image of a plane at z is m_c = f_c/(z − f_c); and a point at distance z blurs on the sensor
  into a disk of diameter  c = D·|z' − z_i|/z_i,  z_i = f_c·z/(z − f_c),  D = f_d/N the (achromatic,
  physical) aperture diameter. With the stop at the thin lens the chief ray passes the lens centre
  undeviated, so the blur disk's *centre* lies at X·z'/z for every channel: a stop-at-lens singlet
  shows axial CA (focus) without a lateral shift of the blur centroid; a stop displaced from the lens
  (see :mod:`lenssim.lens.vignetting`) adds the lateral part.

Units: metres, radians; wavelengths in metres.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.camera import thinlens
from lenssim.lens.distortion import LensConvergenceError, lensfun_radius_px
from lenssim.lens.xp import NP

LAMBDA_D = 587.5618e-9  # m, He d line
LAMBDA_F = 486.1327e-9  # m, H F line
LAMBDA_C = 656.2725e-9  # m, H C line

#: Default channel wavelengths (R, G, B), metres: 610 / 550 / 465 nm, close to the dominant
#: wavelengths of the Rec. 709 / sRGB primaries against D65 (≈ 611, 549, 464 nm, computed with
#: colour-science from the CIE 1931 2° observer; see tests/lens/test_lens_chromatic.py).
DEFAULT_WAVELENGTHS = (610e-9, 550e-9, 465e-9)

CHANNELS = ("R", "G", "B")


# ----------------------------------------------------------------------------- lateral (TCA)
@dataclasses.dataclass(frozen=True)
class TCA:
    """Lensfun TCA poly3 per channel: (v, c, b) for R, G, B (G is (1, 0, 0) in Lensfun profiles)."""

    v: tuple = (1.0, 1.0, 1.0)
    c: tuple = (0.0, 0.0, 0.0)
    b: tuple = (0.0, 0.0, 0.0)

    def channel(self, i):
        return float(self.v[i]), float(self.c[i]), float(self.b[i])

    def is_identity_channel(self, i):
        return self.channel(i) == (1.0, 0.0, 0.0)

    @property
    def is_identity(self):
        return all(self.is_identity_channel(i) for i in range(3))


def tca_radius(r, v, c, b):
    """r_c = r·(v + c·r + b·r²): green radius (normalised) -> channel radius. Array-generic."""
    return r * (v + r * (c + r * b))


def tca_radius_derivative(r, v, c, b):
    """dr_c/dr."""
    return v + r * (2.0 * c + r * 3.0 * b)


def tca_radius_inverse(r_c, v, c, b, n_newton=8):
    """Kernel form (fixed iterations, numpy or Dr.Jit): channel radius -> green radius."""
    r = r_c / v
    for _ in range(n_newton):
        r = r + (r_c - tca_radius(r, v, c, b)) / tca_radius_derivative(r, v, c, b)
    return r


def undistort_radius_tca(r_c, v, c, b, *, tol=1e-15, max_iter=50):
    """float64 inverse of :func:`tca_radius` with a residual check (LensConvergenceError)."""
    rc = np.asarray(r_c, dtype=np.float64)
    r = rc / v
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            e = rc - tca_radius(r, v, c, b)
            if np.all(np.abs(e) < tol):
                break
            r = r + e / tca_radius_derivative(r, v, c, b)
        ok = (np.abs(rc - tca_radius(r, v, c, b)) < 1e-13) & (tca_radius_derivative(r, v, c, b) > 0) & (r >= 0)
    if not np.all(ok):
        raise LensConvergenceError("TCA inverse did not converge (non-monotonic TCA polynomial?)")
    return r


def tca_pixels(pixels_green, K, size, tca: TCA | None, channel: int):
    """Green-channel pixel positions (..., 2) -> the channel's pixel positions (..., 2), float64."""
    if tca is None or tca.is_identity_channel(channel):
        return np.asarray(pixels_green, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    c0 = K[:2, 2]
    R = lensfun_radius_px(size)
    d = (np.asarray(pixels_green, dtype=np.float64) - c0) / R
    r = np.linalg.norm(d, axis=-1, keepdims=True)
    v, c, b = tca.channel(channel)
    return c0 + d * R * (v + r * (c + r * b))


def tca_pixels_inverse(pixels_channel, K, size, tca: TCA | None, channel: int):
    """Inverse of :func:`tca_pixels` (float64, checked; :func:`green_pixels_from_channel` is the
    fixed-iteration kernel form)."""
    if tca is None or tca.is_identity_channel(channel):
        return np.asarray(pixels_channel, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    c0 = K[:2, 2]
    R = lensfun_radius_px(size)
    d = (np.asarray(pixels_channel, dtype=np.float64) - c0) / R
    rc = np.linalg.norm(d, axis=-1, keepdims=True)
    v, c, b = tca.channel(channel)
    r = undistort_radius_tca(rc, v, c, b)
    with np.errstate(all="ignore"):
        g = np.where(rc > 0, r / np.where(rc > 0, rc, 1.0), 1.0 / v)
    return c0 + d * R * g


def green_pixels_from_channel(u, v, K, size, tca: TCA | None, channel: int, xp=NP, n_newton=4):
    """Kernel form of :func:`tca_pixels_inverse` (fixed ``n_newton`` radial Newton steps; numpy or
    Dr.Jit arrays): the channel's pixel coordinates (u, v) -> the green channel's (u, v).
    Identity (the inputs returned) without TCA for this channel."""
    if tca is None or tca.is_identity_channel(channel):
        return u, v
    K = np.asarray(K, dtype=np.float64)
    cx, cy = float(K[0, 2]), float(K[1, 2])
    R = lensfun_radius_px(size)
    dx, dy = (u - cx) * (1.0 / R), (v - cy) * (1.0 / R)
    rc = xp.sqrt(dx * dx + dy * dy)
    vv, cc, bb = tca.channel(channel)
    r = tca_radius_inverse(rc, vv, cc, bb, n_newton)
    g = xp.where(rc > 1e-20, r / xp.where(rc > 1e-20, rc, 1.0), 1.0 / vv)
    return cx + dx * R * g, cy + dy * R * g


# ----------------------------------------------------------------------------- axial
def cauchy_coefficients(n_d, V_d):
    """(A, B [m²]) of n(λ) = A + B/λ² through n_d and n_F − n_C = (n_d − 1)/V_d."""
    B = (n_d - 1.0) / (V_d * (LAMBDA_F**-2 - LAMBDA_C**-2))
    return n_d - B / LAMBDA_D**2, B


def refractive_index(wavelength, n_d, V_d):
    """n(λ) from the two-term Cauchy fit; wavelength in metres (array ok)."""
    A, B = cauchy_coefficients(n_d, V_d)
    return A + B / np.asarray(wavelength, dtype=np.float64) ** 2


def focal_length(wavelength, f_d, n_d, V_d):
    """f(λ) = f_d·(n_d − 1)/(n(λ) − 1) (lensmaker, fixed lens shape); metres."""
    return f_d * (n_d - 1.0) / (refractive_index(wavelength, n_d, V_d) - 1.0)


def object_distance_in_focus(z_sensor, f):
    """Object distance imaged sharply on a sensor at z_sensor (inf when z_sensor <= f: the
    channel's focus lies "beyond infinity"); the thin-lens law solved for the object distance."""
    return f * z_sensor / (z_sensor - f) if z_sensor > f else math.inf


def coc_diameter(z, f, z_sensor, aperture_diameter):
    """Blur-disk diameter on the sensor (metres) of a point at distance z through a thin lens of
    focal length f with the sensor at z_sensor: D·|z_sensor − z_i|/z_i, z_i the image distance
    (:func:`lenssim.camera.thinlens.sensor_distance`)."""
    zi = thinlens.sensor_distance(f, z)
    return aperture_diameter * np.abs(z_sensor - zi) / zi


@dataclasses.dataclass(frozen=True)
class AxialChannel:
    """Per-channel thin-lens parameters for the axial-CA render (all metres)."""

    wavelength: float
    n: float
    focal_length: float
    sensor_distance: float  # common to all channels
    focus_distance: float  # object distance sharp for this channel on that sensor (inf possible)
    aperture_radius: float  # common: the physical aperture, f_d/(2N)


def axial_channels(f_d, focus_distance, f_number, n_d, V_d, wavelengths=DEFAULT_WAVELENGTHS, focus_channel=1):
    """Per-channel thin lenses of a singlet focused (on channel ``focus_channel``) at ``focus_distance``.

    f_d: d-line focal length (m, > 0); focus_distance: m (> f); f_number: N (> 0); n_d > 1; V_d > 0;
    wavelengths: (3,) metres. Returns a list of 3 :class:`AxialChannel`.
    """
    fs = [float(focal_length(w, f_d, n_d, V_d)) for w in wavelengths]
    f_ref = fs[focus_channel]
    z_sensor = float(thinlens.sensor_distance(f_ref, focus_distance))
    a = f_d / (2.0 * f_number)
    return [
        AxialChannel(
            float(w), float(refractive_index(w, n_d, V_d)), f, z_sensor, object_distance_in_focus(z_sensor, f), a
        )
        for w, f in zip(wavelengths, fs, strict=True)
    ]
