"""Stage 1-2: a flat field of known radiance gives the electrons the camera equation predicts.

The prediction is computed here from first principles (constants typed in, QE read from the CSV with
the csv module, integrals with scipy.integrate.quad), not with lenssim's own helpers.
"""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from lenssim.sensor import radiometry
from lenssim.sensor.config import DATA_DIR
from lenssim.sensor.pipeline import Optics, simulate

H_PLANCK, C_LIGHT = 6.62607015e-34, 299792458.0


def _csv_columns(name):
    rows = [r for r in csv.reader(open(DATA_DIR / name)) if r and not r[0].startswith("#")]
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return data[:, 0], data[:, 1:]


def test_irradiance_closed_forms():
    assert radiometry.image_irradiance(1.0, 2.0) == pytest.approx(np.pi / 16, rel=1e-15)  # measured: exact
    # unit magnification (1:1 macro): the working f-number doubles, irradiance / 4
    assert radiometry.image_irradiance(1.0, 2.0, 1.0) == pytest.approx(np.pi / 64, rel=1e-15)
    assert radiometry.image_irradiance(1.0, 2.0, -1.0) == pytest.approx(np.pi / 64, rel=1e-15)
    e = radiometry.image_irradiance(np.ones((2, 3), np.float32), 4.0)
    assert e.shape == (2, 3) and e.dtype == np.float32
    # one photon of 500 nm carries h c / λ (abs=0: approx's default 1e-12 J would pass any energy;
    # a mutation run found h·c·λ passing)
    assert float(radiometry.photon_energy(500e-9)) == pytest.approx(3.972891714e-19, rel=1e-9, abs=0)
    with pytest.raises(ValueError, match="f_number must be > 0"):
        radiometry.image_irradiance(1.0, 0.0)
    # no exposure collects no photons: refused, not 0 (the boundary a mutation run moved)
    with pytest.raises(ValueError, match="exposure_s must be > 0"):
        radiometry.photons_per_pixel(1.0, 1e-11, 0.0, 500e-9)
    with pytest.raises(ValueError, match="exposure_s must be > 0"):
        radiometry.geometric_factor(2.0, 0.0, 1e-11, 1.0, 0.0)


def _quiet(cfg):
    """Keep shot noise, full well, ADC; remove the offsets that are not the camera equation."""
    stages = dict(cfg.stages, dark_current=False, dsnu=False, row_col_noise=False)
    return dataclasses.replace(cfg, stages=stages)


@pytest.mark.parametrize("f_number, magnification", [(2.8, 0.0), (8.0, 0.0), (4.0, 0.25)])
def test_flat_field_monochromatic_electrons_match_camera_equation(ccd, f_number, magnification):
    cfg = _quiet(ccd)
    lam = 550e-9
    wl, qe = _csv_columns("sony_icx285al_qe.csv")
    eta = float(np.interp(lam * 1e9, wl, qe[:, 0]))  # 0.65 from the datasheet curve
    radiance = 0.05  # W m^-2 sr^-1, all within a 1 nm band around 550 nm
    irradiance = radiance * np.pi / (4 * f_number**2 * (1 + magnification) ** 2)
    mu_p_per_s = irradiance * (6.45e-6) ** 2 * lam / (H_PLANCK * C_LIGHT)
    t = 6000.0 / (eta * mu_p_per_s)  # about 6000 e-, well below saturation
    expected_e = eta * 1.0 * mu_p_per_s * t  # fill factor 1
    # the radiance is flat over the 1 nm band, where QE(λ)·λ is averaged: the curve's kink at 550 nm
    # (slopes -0.0004 and -0.0008 per nm) puts the band average 7.706e-5 below the monochromatic value
    from scipy.integrate import quad

    band = quad(lambda x: np.interp(x, wl, qe[:, 0]) * x, 549.5, 550.5, points=[550.0])[0] / (eta * 550.0)
    assert band - 1 == pytest.approx(-7.706e-5, abs=1e-8)
    band_e = expected_e * band
    optics = Optics(f_number, magnification, ((lam - 0.5e-9, lam + 0.5e-9),))
    fr = simulate(np.full((256, 256, 1), radiance, np.float32), cfg, optics, t, seed=3)
    assert fr.stats["clipped_full_well_px"] == 0
    # the noise-free mean is exact to float32 precision (measured 4e-9)
    assert fr.stats["mean_photoelectrons_e"] == pytest.approx(band_e, rel=1e-7)  # float32: 1 ulp = 8e-8
    # the collected electrons and the raw DN (through K and the black level) carry it with shot noise:
    # σ of a 256² mean is √6000/256/6000 = 5e-5 relative (PRNU is normalised to zero mean); tolerance 4σ
    measured = float(fr.electrons.mean())
    assert measured == pytest.approx(band_e, rel=2e-4)
    dn = fr.dn.astype(np.float64).mean() - cfg.black_level_dn
    assert dn / cfg.gain_dn_per_e == pytest.approx(band_e, rel=2e-4)


def test_flat_field_rgb_bands_integrate_qe(ccd, cmos):
    """RGB variant: each band's radiance flat over the band; electrons = Σ_c L_c/|B_c| ∫ QE T λ/(hc) dλ."""
    from scipy.integrate import quad

    bands = ((600e-9, 700e-9), (500e-9, 600e-9), (400e-9, 500e-9))
    rad = np.array([0.01, 0.02, 0.005], np.float32)
    n, t, pitch = 4.0, 0.01, 6.45e-6
    wl, qe = _csv_columns("sony_icx285al_qe.csv")
    g = np.pi / (4 * n * n) * pitch**2 * t
    exp_e = 0.0
    for (lo, hi), lc in zip(bands, rad.astype(np.float64), strict=True):
        f = lambda x: np.interp(x * 1e9, wl, qe[:, 0]) * x / (H_PLANCK * C_LIGHT)  # noqa: E731
        integral = quad(f, lo, hi, points=[x * 1e-9 for x in wl if lo * 1e9 < x < hi * 1e9], limit=200)[0]
        exp_e += g * lc * integral / (hi - lo)
    fr = simulate(np.broadcast_to(rad, (128, 128, 3)).copy(), _quiet(ccd), Optics(n), t, seed=1)
    assert fr.stats["mean_photoelectrons_e"] == pytest.approx(exp_e, rel=1e-7)  # measured 3e-8 (float32)
    assert float(fr.electrons.mean()) == pytest.approx(exp_e, rel=1e-3)  # 4σ of a 128² mean of 1197 e⁻ (2.3e-4)

    # Bayer CMOS: the green sites see QE·T_G integrated over all three bands (crosstalk included)
    wl2, s = _csv_columns("nikon_d5100_npl_rgb.csv")
    cfg = _quiet(cmos)
    g2 = np.pi / (4 * n * n) * (4.78e-6) ** 2 * t
    for colour, (dy, dx) in ((0, (0, 0)), (1, (0, 1)), (2, (1, 1))):  # RGGB
        e = 0.0
        for (lo, hi), lc in zip(bands, rad.astype(np.float64), strict=True):
            f = lambda x, colour=colour: 0.45 * np.interp(x * 1e9, wl2, s[:, colour]) * x / (H_PLANCK * C_LIGHT)  # noqa: E731
            e += g2 * lc * quad(f, lo, hi, limit=400)[0] / (hi - lo)
        fr = simulate(np.broadcast_to(rad, (128, 128, 3)).copy(), cfg, Optics(n), t, seed=2, preview=False)
        sites = fr.electrons[dy::2, dx::2]
        assert float(sites.mean()) == pytest.approx(e, rel=0.01), colour


def test_exposure_and_aperture_scale_linearly(ccd):
    cfg = dataclasses.replace(ccd, stages={k: False for k in ccd.stages} | {"radiometry": True, "qe": True})
    img = np.full((8, 8, 3), 1.0, np.float32)
    e1 = simulate(img, cfg, Optics(4.0), 0.001).stats["mean_photoelectrons_e"]
    e2 = simulate(img, cfg, Optics(4.0), 0.002).stats["mean_photoelectrons_e"]
    e3 = simulate(img, cfg, Optics(8.0), 0.002).stats["mean_photoelectrons_e"]
    assert e2 == pytest.approx(2 * e1, rel=1e-12)  # measured: exact (factors of 2)
    assert e3 == pytest.approx(e2 / 4, rel=1e-12)
