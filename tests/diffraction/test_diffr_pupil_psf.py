"""The pupil-function PSF (lenssim.diffraction.pupil) against analytic references: the Airy
pattern of a stigmatic singlet on the axis, the Strehl ratio of a known defocus (exact and
Maréchal), the PSF's own peak ratio, and the vignetted pupil off the axis."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.diffraction import optics, pupil
from lenssim.lenssystem import camera
from lenssim.lenssystem.readers import load_lens

pytest.importorskip("scipy")
LENSES = Path(__file__).resolve().parents[2] / "lenses"
D_LINE = 587.56


def _lens(name, f_number, pitch_m=2e-6, size=(64, 48)):
    p = load_lens(LENSES / name)
    w, h = size
    return camera.focus_lens(
        p, (610.0, D_LINE, 465.0), f_number, None, w, h, (pitch_m, pitch_m), ((w - 1) / 2, (h - 1) / 2)
    )


def _box_airy(radius_px, pitch_m, wavelength_m, f_number, sub=16):
    """optics.airy_irradiance integrated over each pixel of a (2r+1)² kernel, normalised to sum 1."""
    off = (np.arange(sub) + 0.5) / sub - 0.5
    ax = (np.arange(-radius_px, radius_px + 1)[:, None] + off[None, :]).ravel() * pitch_m
    x, y = np.meshgrid(ax, ax)
    size = 2 * radius_px + 1
    ref = optics.airy_irradiance(np.hypot(x, y), wavelength_m, f_number).reshape(size, sub, size, sub).sum(axis=(1, 3))
    return ref / ref.sum()


@pytest.mark.parametrize("f_number,pitch_m", [(16.0, 2e-6), (11.0, 1e-6)])
def test_stigmatic_singlet_on_axis_gives_the_airy_pattern(f_number, pitch_m):
    """lenses/asphere-pcx-50.toml (k = −n², free of spherical aberration at the d line) stopped
    down: its wave PSF, box-integrated, is the Airy pattern at its working f-number."""
    lens = _lens("asphere-pcx-50.toml", f_number, pitch_m)
    wf = pupil.wavefront(lens, D_LINE, (0.0, 0.0))
    n_w = wf.working_f_number
    # the working f-number of the traced pupil is the camera's (radiometric, lenssystem.pupil)
    assert n_w == pytest.approx(lens.working_f_number, rel=2e-3)
    for aberrations in (True, False):
        k = pupil.pupil_psf(wf, (pitch_m * 1e3,) * 2, radius_px=30, aberrations=aberrations)
        ref = _box_airy(k.shape[0] // 2, pitch_m, D_LINE * 1e-9, n_w)
        err = np.abs(k - ref).max() / ref.max()
        assert err < 4e-3, err  # measured 1.8e-3 (f/16), 1.6e-3 (f/11) with the 64² pupil grid
    fwhm = pupil.fwhm_m(wf)
    assert fwhm == pytest.approx(float(optics.airy_fwhm(D_LINE * 1e-9, n_w)), rel=2e-3)  # measured 5.4e-4
    assert pupil.strehl_ratio(wf) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("w020_waves", [0.05, 0.1, 0.2])
def test_defocus_strehl_ratio(w020_waves):
    """Pure defocus W = W020·ρ² on a round pupil: the Strehl ratio at the reference point is
    [sin(πW020)/(πW020)]² exactly, ≈ exp(−(2πσ)²) with σ = W020/√12 (Maréchal); the RMS with
    piston removed is W020/√12; and the wave PSF's own peak over the unaberrated one is it."""
    lens = _lens("asphere-pcx-50.toml", 16.0)
    wf0 = pupil.wavefront(lens, D_LINE, (0.0, 0.0))
    sin_u = wf0.sin_aperture
    dz = -w020_waves * D_LINE * 1e-6 / (sin_u**2 / 2.0)  # W020 = −Δz sin²U′/2
    wf = pupil.wavefront(dataclasses.replace(lens, sensor_z_mm=lens.sensor_z_mm + dz), D_LINE, (0.0, 0.0))
    sigma = w020_waves / math.sqrt(12.0)
    assert pupil.rms_wavefront_waves(wf) == pytest.approx(sigma, rel=5e-3)
    strehl = pupil.strehl_ratio(wf)
    exact = (math.sin(math.pi * w020_waves) / (math.pi * w020_waves)) ** 2
    assert strehl == pytest.approx(exact, abs=2e-3)  # measured within 6.7e-4 (W020 = 0.2: 0.87447 vs 0.87514)
    marechal = math.exp(-((2.0 * math.pi * sigma) ** 2))
    assert strehl == pytest.approx(marechal, abs=3e-3)  # the approximation: 1.6e-3 off at W020 = 0.2
    peak = pupil.psf_grid(wf, True).intensity.max() / pupil.psf_grid(wf, False).intensity.max()
    assert peak == pytest.approx(strehl, rel=1e-6)


def test_vignetted_pupil_off_axis():
    """The double Gauss wide open (f/2.03) vignettes at the frame's corner: fewer pupil cells pass, the
    kernel is no longer round, and it stays normalised and point-symmetric."""
    lens = _lens("dgauss50.toml", None, pitch_m=4e-6, size=(6000, 4000))
    axis = pupil.wavefront(lens, D_LINE, (0.0, 0.0))
    corner = pupil.wavefront(lens, D_LINE, (-11.0, -7.0))
    cell = abs(np.linalg.det(axis.grid_to_u)), abs(np.linalg.det(corner.grid_to_u))
    area_axis, area_corner = axis.amplitude.sum() * cell[0], corner.amplitude.sum() * cell[1]
    assert area_corner < 0.8 * area_axis  # measured 0.51 (the cat's eye)
    k = pupil.pupil_psf(corner, (4e-3, 4e-3), radius_px=6)
    assert k.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(k, k[::-1, ::-1], atol=1e-6 * k.max())
    # the cat's eye is narrower along the radius (x, y ∝ the field direction) than across it
    d = np.array([-11.0, -7.0]) / math.hypot(11.0, 7.0)
    yy, xx = np.mgrid[-6:7, -6:7]
    radial = ((xx * d[0] + yy * d[1]) ** 2 * k).sum()
    tangential = ((-xx * d[1] + yy * d[0]) ** 2 * k).sum()
    assert radial > 1.1 * tangential  # a narrower pupil spreads more


@pytest.mark.parametrize("f_number,pitch_m", [(16.0, 2e-6), (11.0, 3e-6)])
def test_applied_kernel_is_the_airy_pattern_at_the_pixel_centres(f_number, pitch_m):
    """The kernel the stage applies to a rendered image (pupil.band_limited_kernel: no second pixel
    box) is, for λN ≥ 2 px, the Airy irradiance at the pixel centres × p² (the true PSF's samples,
    not renormalised over the kernel), and sums to 1."""
    lens = _lens("asphere-pcx-50.toml", f_number, pitch_m)
    wf = pupil.wavefront(lens, D_LINE, (0.0, 0.0))
    n_w, lam = wf.working_f_number, D_LINE * 1e-9
    assert lam * n_w >= 2.0 * pitch_m
    k = pupil.band_limited_kernel(wf, (pitch_m * 1e3,) * 2, radius_px=30)
    ax = np.arange(-30, 31) * pitch_m
    x, y = np.meshgrid(ax, ax)
    ref = optics.airy_irradiance(np.hypot(x, y), lam, n_w) * pitch_m**2 * math.pi / (4.0 * (lam * n_w) ** 2)
    err = np.abs(k - ref).max() / ref.max()
    assert err < 1e-3, err  # measured 4.2e-4 (f/16, 2 um), 2.4e-4 (f/11, 3 um)
    assert k.sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("f_number,pitch_m", [(4.0, 4e-6), (8.0, 3e-6)])
def test_applied_kernel_spectrum_is_the_otf_without_pixel_sinc(f_number, pitch_m):
    """PSFs smaller than 2 px: the kernel's DFT is the circular MTF at the grid's frequencies within
    Nyquist (no sinc(p nu) of a pixel box, no aliases folded in), real."""
    lens = _lens("asphere-pcx-50.toml", f_number, pitch_m)
    wf = pupil.wavefront(lens, D_LINE, (0.0, 0.0))
    k = pupil.band_limited_kernel(wf, (pitch_m * 1e3,) * 2)
    spectrum = np.fft.fft2(np.fft.ifftshift(k))
    f = np.fft.fftfreq(k.shape[0])
    mtf = optics.circular_mtf(np.hypot(f[None, :], f[:, None]) / pitch_m, D_LINE * 1e-9, wf.working_f_number)
    assert np.abs(spectrum - mtf).max() < 4e-3  # measured 2.1e-3 (the 64² pupil grid's autocorrelation)
    boxed = mtf * np.sinc(f[None, :]) * np.sinc(f[:, None])
    assert np.abs(spectrum - boxed).max() > 0.05  # the box-integrated kernel's spectrum is told apart (0.28, 0.064)
