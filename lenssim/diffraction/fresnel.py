"""The Fresnel diffraction pattern of a finite pinhole: the exact scalar PSF of a circular
opening in the near field, where the Fraunhofer (Airy) pattern does not hold.

A point at depth z in front of an opening of radius a lights the sensor at z' behind it with
the Fresnel–Kirchhoff amplitude (paraxial; Born & Wolf, *Principles of Optics*, 7th ed., §8.8,
the Fresnel diffraction at a circular aperture, with Lommel's functions; Goodman, *Introduction
to Fourier Optics*, 3rd ed., §4.2):

    U(r) = (2π / (λ z')) ∫₀^a exp(iπ ρ² / (λ z_eff)) J0(2π ρ r / (λ z')) ρ dρ,
    1 / z_eff = 1 / z' + 1 / z        (a spherical wave from the point; z = ∞: a plane wave)

for unit incident amplitude, so that ∫|U|² dA = π a², the flux through the opening (Parseval:
the Fresnel transform is unitary). The irradiance per unit flux, |U|² / (π a²) in m⁻², is the
PSF; it is centred on the chief ray through the opening's centre (the pattern shifts, it does
not change, over the paraxial field), and it contains the geometric shadow of the opening,
a disk of radius a·z'/z_eff = a·(1 + z'/z): rays through a finite pinhole must therefore come from
its centre when this PSF is applied, or the geometric blur is counted twice.

The Fresnel number N_F = a² / (λ z_eff) says which regime holds: N_F ≪ 1 is the far field,
where U → the Airy amplitude of the working f-number N = z'/(2a) (Born & Wolf §8.5.2); N_F ≫ 1
is the geometric shadow with edge fringes; the sharpest pinhole has N_F ≈ 1. Rayleigh, "On
pin-hole photography", Phil. Mag. 31 (1891) 87–99, put the best diameter at d ≈ 1.9·√(f·λ)
(N_F ≈ 0.9); Young, "Pinhole optics", Appl. Opt. 10 (1971) 2763–2767, measured and computed the
resolution of pinholes across both regimes and found the optimum depends on the criterion. The
peak irradiance per unit flux, ∝ sin²(x)/x with x = π a² / (2 λ z_eff), is largest where
tan x = 2x (x = 1.16556): d = 1.7228·√(λ z_eff) (:data:`PEAK_OPTIMUM_FACTOR`).

Units: SI (metres); PSF arrays axis 0 = y (rows), axis 1 = x (columns), odd sizes, centred.
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.diffraction.optics import pinhole_geometric_blur
from lenssim.diffraction.psf import Aperture

#: The root of tan x = 2x in (0, π/2): where sin²(x)/x, the on-axis irradiance per unit flux, peaks.
PEAK_OPTIMUM_X = 1.1655611852072114
#: d/√(λ z_eff) at the peak-irradiance optimum: 2·√(2x/π) = 1.7228...
PEAK_OPTIMUM_FACTOR = 2.0 * math.sqrt(2.0 * PEAK_OPTIMUM_X / math.pi)
#: Default PSF extent beyond the geometric shadow, in units of λN (N = z'/d).
DEFAULT_HALO_LAMBDA_N = 16.0


def effective_distance(sensor_distance_m, object_distance_m=math.inf):
    """z_eff (m) = 1 / (1/z' + 1/z): the distance of the Fresnel phase of a spherical wave from a
    point at depth z (m, > 0, inf for a plane wave) through an opening z' (m, > 0) before the sensor."""
    z = np.asarray(object_distance_m, np.float64)
    return 1.0 / (1.0 / np.asarray(sensor_distance_m, np.float64) + np.where(np.isinf(z), 0.0, 1.0 / z))


def fresnel_number(diameter_m, wavelength_m, sensor_distance_m, object_distance_m=math.inf):
    """N_F = a² / (λ z_eff) of an opening of diameter d = 2a (dimensionless)."""
    a = 0.5 * np.asarray(diameter_m, np.float64)
    return a * a / (np.asarray(wavelength_m) * effective_distance(sensor_distance_m, object_distance_m))


def _check(wavelength_m, diameter_m, sensor_distance_m, object_distance_m):
    for name, v in (
        ("wavelength_m", wavelength_m),
        ("diameter_m", diameter_m),
        ("sensor_distance_m", sensor_distance_m),
    ):
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise ValueError(f"{name} must be a finite number > 0 (got {v})")
    if not float(object_distance_m) > 0 or math.isnan(float(object_distance_m)):
        raise ValueError(f"object_distance_m must be > 0 or inf (got {object_distance_m})")


def amplitude(r_m, wavelength_m, diameter_m, sensor_distance_m, object_distance_m=math.inf, chunk=256):
    """Complex amplitude U(r) (m⁻¹ per unit incident amplitude; ∫|U|² dA = π a²) at radii ``r_m``
    (m, ≥ 0, any shape) on the sensor, by Gauss–Legendre quadrature over ρ/a ∈ [0, 1] with enough
    nodes for the integrand's phase and Bessel oscillations (converged to ~1e-12)."""
    from scipy.special import j0

    _check(wavelength_m, diameter_m, sensor_distance_m, object_distance_m)
    lam, zp = float(wavelength_m), float(sensor_distance_m)
    a = 0.5 * float(diameter_m)
    nf = float(fresnel_number(diameter_m, lam, zp, object_distance_m))
    r = np.abs(np.asarray(r_m, np.float64))
    flat = r.ravel()
    out = np.empty(flat.shape, np.complex128)
    scale = 2.0 * math.pi * a * a / (lam * zp)
    for start in range(0, flat.size, chunk):
        rr = flat[start : start + chunk]
        v = 2.0 * math.pi * a * rr / (lam * zp)  # Bessel argument at ρ = a
        n = int(48 + 1.5 * (math.pi * nf + (float(v.max()) if v.size else 0.0)))
        t, w = np.polynomial.legendre.leggauss(n)
        t, w = 0.5 * (t + 1.0), 0.5 * w
        phase = np.exp(1j * math.pi * nf * t * t) * (w * t)
        out[start : start + chunk] = scale * (j0(np.outer(v, t)) @ phase)
    return out.reshape(r.shape)


def irradiance_per_flux(r_m, wavelength_m, diameter_m, sensor_distance_m, object_distance_m=math.inf):
    """The PSF |U(r)|² / (π a²) (m⁻²: integrates to 1 over the sensor plane) at radii ``r_m`` (m)."""
    a = 0.5 * float(diameter_m)
    return np.abs(amplitude(r_m, wavelength_m, diameter_m, sensor_distance_m, object_distance_m)) ** 2 / (
        math.pi * a * a
    )


def peak_per_flux(wavelength_m, diameter_m, sensor_distance_m, object_distance_m=math.inf):
    """Closed form of the on-axis PSF (m⁻²): U(0) = (π a²/(λ z'))·e^{ix}·sin(x)/x, so
    I(0)/flux = (π a² / (λ z')²)·(sin x / x)², x = π N_F / 2 (→ the Airy peak π/(4 λ² N²) as
    N_F → 0; zero where N_F is even: the Fresnel zones cancel on the axis)."""
    _check(wavelength_m, diameter_m, sensor_distance_m, object_distance_m)
    a = 0.5 * float(diameter_m)
    x = 0.5 * math.pi * float(fresnel_number(diameter_m, wavelength_m, sensor_distance_m, object_distance_m))
    s = 1.0 if x == 0 else math.sin(x) / x
    return math.pi * a * a / (float(wavelength_m) * float(sensor_distance_m)) ** 2 * s * s


def shadow_radius(diameter_m, sensor_distance_m, object_distance_m=math.inf):
    """Radius (m) of the opening's geometric shadow on the sensor: a·(1 + z'/z)."""

    return 0.5 * float(pinhole_geometric_blur(diameter_m, sensor_distance_m, object_distance_m))


def pixel_psf(
    wavelength_m,
    diameter_m,
    sensor_distance_m,
    pixel_pitch_m,
    object_distance_m=math.inf,
    radius_px: int | None = None,
    subsamples: int | None = None,
) -> np.ndarray:
    """The Fresnel PSF integrated over each pixel (box), normalised to sum 1.

    wavelength_m, diameter_m (the opening d), sensor_distance_m (z'): m, > 0. pixel_pitch_m:
    (p_x, p_y) m or one number. object_distance_m: depth z of the imaged point (m, > 0; inf: a
    plane wave). radius_px: half-size of the (2R+1)² array (default: the geometric shadow plus
    :data:`DEFAULT_HALO_LAMBDA_N`·λN, N = z'/d). subsamples: midpoint samples per pixel and axis
    (default: enough for the irradiance's band limit 1/(λN), at least 3).

    The irradiance is band-limited (its spectrum, the autocorrelation of the pupil, ends at
    d/(λ z') = 1/(λN)), so a radial profile on a λN/32 grid, interpolated, and a midpoint rule
    finer than λN per sample integrate it over the pixel exactly to well below 1e-4.
    """
    px, py = (float(pixel_pitch_m), float(pixel_pitch_m)) if np.ndim(pixel_pitch_m) == 0 else map(float, pixel_pitch_m)
    lam = float(wavelength_m)
    n_work = float(sensor_distance_m) / float(diameter_m)
    lam_n = lam * n_work
    if radius_px is None:
        extent = shadow_radius(diameter_m, sensor_distance_m, object_distance_m) + DEFAULT_HALO_LAMBDA_N * lam_n
        radius_px = int(math.ceil(extent / min(px, py)))
    radius_px = int(radius_px)
    if subsamples is None:
        subsamples = max(4, int(math.ceil(4.0 * max(px, py) / lam_n)) + 1)
    s = int(subsamples)
    r_max = math.hypot(px, py) * (radius_px + 1.0)
    step = lam_n / 32.0
    radial = np.arange(0.0, r_max + 2 * step, step)
    profile = irradiance_per_flux(radial, lam, diameter_m, sensor_distance_m, object_distance_m)
    offs = (np.arange(s) + 0.5) / s - 0.5
    idx = np.arange(-radius_px, radius_px + 1)
    xs = (idx[:, None] + offs[None, :]).ravel() * px  # (n·s,) sub-sample x positions
    ys = (idx[:, None] + offs[None, :]).ravel() * py
    n = len(idx)
    psf = np.empty((n, n))
    for i in range(n):  # one row of pixels at a time (memory: n·s² samples)
        yy = ys[i * s : (i + 1) * s]
        rr = np.hypot(xs[None, :], yy[:, None])
        vals = np.interp(rr, radial, profile)
        psf[i] = vals.reshape(s, n, s).sum(axis=(0, 2))
    return psf / psf.sum()


#: Radial samples of a :class:`FresnelOTF` table over 0..its support.
OTF_SAMPLES = 4096


def defocus_nodes(fresnel_n) -> int:
    """Gauss–Legendre nodes of :func:`defocus_otf` for Fresnel number N_F: 32 + 3πN_F (the
    phase's oscillations, three nodes per half period)."""
    return int(32 + 3.0 * math.pi * float(fresnel_n))


def otf_memory_bytes(fresnel_n, samples: int | None = None) -> float:
    """Bytes a :class:`FresnelOTF` table for Fresnel number N_F needs at once: numpy's
    Gauss–Legendre rule builds an n × n companion matrix (≈ 3 float64 n² arrays while it finds its
    eigenvalues), and the integrand is ``samples`` × n float64 (≈ 6 temporaries); n =
    :func:`defocus_nodes`."""
    n = float(defocus_nodes(fresnel_n))
    m = float(OTF_SAMPLES if samples is None else samples)
    return 8.0 * n * (3.0 * n + 6.0 * m)


def defocus_otf(sigma, fresnel_n):
    """The OTF of the Fresnel pattern at ν = σ·ν_c (σ ∈ [0, 1], ν_c = 1/(λN) = d/(λ z')), for
    Fresnel number N_F (the quadratic pupil phase π N_F (ρ/a)² is a defocus of N_F/2 waves).

    The OTF is the normalised autocorrelation of the pupil circ(ρ/a)·exp(iπρ²/(λ z_eff)) at the
    shift s = λz'ν = 2aσ (Goodman §6.3; Hopkins, Proc. R. Soc. A 231 (1955) 91, the defocused
    OTF): the phases of the two shifted copies differ by 2π ξ·s/(λ z_eff), linear in ξ, so with
    ξ_x + s/2 = a·sin θ over the lens-shaped overlap

        OTF(σ) = (4/π) ∫_{asin σ}^{π/2} cos(4π N_F σ (sin θ − σ)) cos²θ dθ,

    real, 1 at σ = 0, 0 at σ = 1; N_F = 0 gives the circular pupil's (2/π)(φ − cos φ sin φ).
    Gauss–Legendre in θ (a smooth integrand) with nodes for the phase's oscillations."""
    sigma = np.clip(np.asarray(sigma, np.float64), 0.0, 1.0)
    nf = float(fresnel_n)
    n = defocus_nodes(nf)
    t, w = np.polynomial.legendre.leggauss(n)
    lo = np.arcsin(sigma)[..., None]
    half = 0.5 * (0.5 * math.pi - lo)
    theta = lo + half * (t + 1.0)
    s = sigma[..., None]
    f = np.cos(4.0 * math.pi * nf * s * (np.sin(theta) - s)) * np.cos(theta) ** 2
    return (4.0 / math.pi) * (f * (w * half)).sum(axis=-1)


class FresnelOTF:
    """A channel's OTF of the Fresnel PSF (band-averaged over its spectrum), with the interface of
    :class:`lenssim.diffraction.psf.OTF`: ``otf(nu_x, nu_y)`` (cycles/m on the sensor, broadcasts),
    ``support`` (cycles/m: 0 beyond it), ``f_number`` (N = z'/d), ``spectrum``, ``aperture``.

    diameter_m, sensor_distance_m (z'), object_distance_m (z, inf: a plane wave): m. The PSF is
    applied exactly through it (compact support), like the Airy pattern."""

    def __init__(
        self, spectrum, diameter_m: float, sensor_distance_m: float, object_distance_m: float = math.inf, aperture=None
    ):

        lam = np.asarray(spectrum.wavelengths_m, np.float64)
        for v in lam:
            _check(v, diameter_m, sensor_distance_m, object_distance_m)
        self.spectrum, self.aperture = spectrum, aperture if aperture is not None else Aperture()
        self.diameter_m, self.sensor_distance_m = float(diameter_m), float(sensor_distance_m)
        self.object_distance_m = float(object_distance_m)
        self.f_number = self.sensor_distance_m / self.diameter_m
        self.support = float(1.0 / (lam.min() * self.f_number))
        nu = np.linspace(0.0, self.support, OTF_SAMPLES)
        values = np.zeros_like(nu)
        for wi, li in zip(spectrum.normalised_weights, lam, strict=True):
            cut = 1.0 / (li * self.f_number)
            inside = nu < cut
            nf = float(fresnel_number(diameter_m, li, sensor_distance_m, object_distance_m))
            values[inside] += wi * defocus_otf(nu[inside] / cut, nf)
        self._radial = nu, values

    def __call__(self, nu_x, nu_y):
        rho, values = self._radial
        return np.interp(np.hypot(np.asarray(nu_x, np.float64), np.asarray(nu_y, np.float64)), rho, values, right=0.0)
