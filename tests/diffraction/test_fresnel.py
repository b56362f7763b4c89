"""The Fresnel PSF of a finite pinhole (lenssim.diffraction.fresnel) against its limits.

- Far field (Fresnel number a²/(λz) ≪ 1): the Airy pattern of N = z'/d (Born & Wolf §8.5.2),
  with its peak π/(4λ²N²) per unit flux.
- Near field (a²/(λz) ≫ 1): the geometric shadow, a uniform disk of radius a·(1 + z'/z),
  whose encircled energy grows as (r/r_g)².
- On axis: the closed form (πa²/(λz')²)·(sin x/x)², x = πN_F/2, whose maximum per unit flux
  (tan x = 2x) is at d = 1.7228·√(λz_eff).
- Energy: ∫|U|² dA = πa² (the quadrature's flux), and the pixel PSF sums to 1.
"""

import math

import numpy as np
import pytest

from lenssim.diffraction import fresnel, optics

LAM, ZP = 550e-9, 0.05


@pytest.mark.parametrize("lam", [465e-9, 550e-9, 610e-9])
def test_far_field_is_the_airy_pattern(lam):
    d = 0.02e-3  # N_F = 0.0036 at 550 nm
    n = ZP / d
    assert fresnel.fresnel_number(d, lam, ZP) < 0.005
    r = np.linspace(0.0, 6.0 * lam * n, 301)
    got = fresnel.irradiance_per_flux(r, lam, d, ZP)
    peak = math.pi / (4 * lam**2 * n**2)
    want = optics.airy_irradiance(r, lam, n) * peak
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-4 * peak)
    # the first dark ring at 1.22 λN
    r0 = float(optics.airy_first_zero_radius(lam, n))
    assert fresnel.irradiance_per_flux(np.array([r0]), lam, d, ZP)[0] < 1e-5 * peak


def test_near_field_is_the_geometric_shadow():
    d, z = 2.0e-3, 0.5  # N_F = 33 (spherical wave from 0.5 m)
    assert fresnel.fresnel_number(d, LAM, ZP, z) > 30
    rg = fresnel.shadow_radius(d, ZP, z)
    assert rg == pytest.approx(0.5 * d * (1 + ZP / z))
    r = np.linspace(0.0, 1.3 * rg, 8001)
    i = fresnel.irradiance_per_flux(r, LAM, d, ZP, z)
    ee = np.concatenate([[0.0], np.cumsum(0.5 * (i[1:] * r[1:] + i[:-1] * r[:-1]) * np.diff(r)) * 2 * np.pi])
    # measured (N_F = 40): 0.0908, 0.2525, 0.4916, 0.6403 at 0.3, 0.5, 0.7, 0.8 r_g; the edge
    # fringes (a Fresnel scale √(λz_eff) wide) still move 0.9 r_g to 0.846 (0.815 at N_F = 90)
    for frac in (0.3, 0.5, 0.7, 0.8):
        k = np.searchsorted(r, frac * rg)
        assert ee[k] == pytest.approx(frac**2, rel=0.015), frac
    assert ee[np.searchsorted(r, 1.0 * rg)] > 0.95
    assert ee[np.searchsorted(r, 1.2 * rg)] > 0.99
    # ... and a wave from a nearer point casts a larger shadow: the edge moves with (1 + z'/z)
    i_far = fresnel.irradiance_per_flux(np.array([1.05 * 0.5 * d]), LAM, d, ZP, math.inf)[0]
    assert i[np.searchsorted(r, 1.05 * 0.5 * d)] > 3 * i_far  # measured 4.7×


@pytest.mark.parametrize("d,z", [(0.1e-3, math.inf), (0.3e-3, math.inf), (0.3e-3, 0.4), (1.0e-3, 2.0)])
def test_on_axis_closed_form_and_flux(d, z):
    got = fresnel.irradiance_per_flux(np.array([0.0]), LAM, d, ZP, z)[0]
    assert got == pytest.approx(fresnel.peak_per_flux(LAM, d, ZP, z), rel=1e-9)
    n = ZP / d
    r = np.linspace(0.0, 60 * LAM * n, 12001)
    i = fresnel.irradiance_per_flux(r, LAM, d, ZP, z)
    flux = np.trapezoid(2 * np.pi * r * i, r)
    # the rest lies beyond 60 λN: the Airy-like r⁻³ tail holds ≈ 2/(π²·60) = 0.34 % there
    assert 0.994 < flux < 0.998


def test_peak_per_flux_optimum_is_1_723_sqrt_f_lambda():
    assert math.tan(fresnel.PEAK_OPTIMUM_X) == pytest.approx(2 * fresnel.PEAK_OPTIMUM_X, rel=1e-12)
    d = np.linspace(0.5, 3.0, 2501) * math.sqrt(LAM * ZP)
    peak = np.array([fresnel.peak_per_flux(LAM, v, ZP) for v in d])
    best = d[np.argmax(peak)] / math.sqrt(LAM * ZP)
    assert best == pytest.approx(fresnel.PEAK_OPTIMUM_FACTOR, abs=2e-3)
    assert fresnel.PEAK_OPTIMUM_FACTOR == pytest.approx(1.7228, abs=1e-4)
    # 9 % below Rayleigh's 1.9: the criteria differ, not the physics
    assert fresnel.PEAK_OPTIMUM_FACTOR / optics.RAYLEIGH_PINHOLE_FACTOR == pytest.approx(0.9068, abs=1e-3)


def test_pixel_psf_far_field_matches_box_integrated_airy():
    d, pitch = 0.05e-3, 20e-6  # N = 1000, λN = 0.55 mm = 27.5 px
    n = ZP / d
    psf = fresnel.pixel_psf(LAM, d, ZP, pitch, radius_px=60)
    assert psf.shape == (121, 121) and psf.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(psf, psf[::-1, ::-1], atol=1e-15)
    np.testing.assert_allclose(psf, psf.T, atol=1e-15)
    sub = 8
    offs = ((np.arange(sub) + 0.5) / sub - 0.5) * pitch
    idx = np.arange(-60, 61) * pitch
    x = (idx[:, None] + offs[None, :]).ravel()
    rr = np.hypot(x[None, :], x[:, None])
    airy = optics.airy_irradiance(rr, LAM, n).reshape(121, sub, 121, sub).sum(axis=(1, 3))
    airy /= airy.sum()
    np.testing.assert_allclose(psf, airy, rtol=0, atol=2e-3 * airy.max())


def test_pixel_psf_anisotropic_pitch_and_bad_input():
    psf = fresnel.pixel_psf(LAM, 0.3e-3, ZP, (10e-6, 20e-6), radius_px=30)
    assert psf.sum() == pytest.approx(1.0)
    assert psf[30, 31] > psf[31, 30]  # the x neighbour (column) is 10 µm away, the y neighbour (row) 20 µm
    for bad in (dict(wavelength_m=-1.0), dict(diameter_m=0.0), dict(sensor_distance_m=math.nan)):
        args = dict(wavelength_m=LAM, diameter_m=0.3e-3, sensor_distance_m=ZP)
        args.update(bad)
        with pytest.raises(ValueError):
            fresnel.amplitude(np.array([0.0]), **args)
