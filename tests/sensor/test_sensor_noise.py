"""Stages 3-4: noise statistics, fixed patterns that belong to one sensor instance, clipping counts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenssim.sensor import noise
from lenssim.sensor.pipeline import Optics, simulate

LAM = 525e-9
OPT = Optics(2.0, 0.0, ((LAM - 0.5e-9, LAM + 0.5e-9),))


def _flat(cfg, electrons, shape=(256, 256)):
    """Radiance (H, W, 1) and exposure that give ``electrons`` mean photo-electrons per pixel."""
    t = cfg.exposure_s
    one = simulate(
        np.ones((2, 2, 1), np.float32),
        dataclasses.replace(cfg, stages={k: False for k in cfg.stages} | {"radiometry": True, "qe": True}),
        OPT,
        t,
    )
    per_unit = one.stats["mean_photoelectrons_e"]
    return np.full((*shape, 1), electrons / per_unit, np.float32), t


@pytest.mark.parametrize("gain", [0.2519375, 0.1])
def test_temporal_variance_equals_photon_transfer_model(ccd, gain):
    """var(A − B)/2 = K²(σd² + μe) + σq² (EMVA 1288 eq. 8), μe including the dark signal."""
    cfg = dataclasses.replace(ccd, gain_dn_per_e=gain)
    n = 256 * 256
    tol = 4 * np.sqrt(2 / (n - 1))  # 4 σ of a variance estimated from n pixels
    for level in (0.0, 50.0, 500.0, 3000.0, 9000.0, 14000.0):
        rad, t = _flat(cfg, level)
        a = simulate(rad, cfg, OPT, t, seed=11, frame_index=0, preview=False)
        b = simulate(rad, cfg, OPT, t, seed=11, frame_index=1, preview=False)
        assert a.stats["clipped_adc_high_px"] == 0
        var = 0.5 * np.var(a.dn.astype(np.float64) - b.dn, ddof=1)
        mu_e = 0.5 * (a.stats["mean_electrons_e"] + b.stats["mean_electrons_e"])
        model = gain**2 * (cfg.read_noise_e**2 + mu_e) + 1 / 12
        assert var / model - 1 == pytest.approx(0, abs=tol), (level, var, model)
    # a negative control: the model without shot noise is far off at high signal
    assert abs(var / (gain**2 * cfg.read_noise_e**2 + 1 / 12) - 1) > 0.5


def test_fixed_patterns_belong_to_the_sensor_instance(ccd):
    cfg = dataclasses.replace(
        ccd, stages=dict(ccd.stages, shot_noise=False, read_noise=False), row_noise_dn=0.5, col_noise_dn=0.5
    )
    rad, t = _flat(cfg, 4000.0, (64, 80))
    f1 = simulate(rad, cfg, OPT, t, seed=1, frame_index=0).dn
    f2 = simulate(rad, cfg, OPT, t, seed=2, frame_index=7).dn
    assert np.array_equal(f1, f2)  # PRNU, DSNU, row/col: the same in every frame of this sensor
    assert f1.std() > 5  # and they are really there (PRNU 1 % of 4000 e- ≈ 10 DN)
    other = simulate(rad, dataclasses.replace(cfg, seed=cfg.seed + 1), OPT, t, seed=1).dn
    assert not np.array_equal(f1, other)
    assert np.corrcoef(f1.ravel(), other.ravel())[0, 1] < 0.1
    # with temporal noise on, frames differ but share the pattern
    a = simulate(rad, ccd, OPT, t, seed=1, frame_index=0).dn.astype(float)
    b = simulate(rad, ccd, OPT, t, seed=1, frame_index=1).dn.astype(float)
    c = simulate(rad, ccd, OPT, t, seed=1, frame_index=0).dn.astype(float)
    assert not np.array_equal(a, b) and np.array_equal(a, c)  # same (seed, frame) → same frame
    # correlation between two frames = pattern variance / total variance
    pattern = (0.01 * 4000) ** 2 + ccd.dsnu_e**2
    temporal = 4000 + ccd.dark_current_e_per_s * t + ccd.read_noise_e**2
    assert np.corrcoef(a.ravel(), b.ravel())[0, 1] == pytest.approx(pattern / (pattern + temporal), abs=0.04)


def test_pattern_statistics_are_the_configured_ones():
    p = noise.prnu_gain(5, (300, 200), 0.01)
    # normalised exactly (float32: measured |mean - 1| = 0, std 2e-8 relative)
    assert p.mean() == pytest.approx(1.0, abs=1e-7) and p.std() == pytest.approx(0.01, rel=1e-6)
    d = noise.dsnu_offset(5, (300, 200), 3.0)
    assert d.std() == pytest.approx(3.0, rel=1e-6)
    assert np.corrcoef(p.ravel(), d.ravel())[0, 1] == pytest.approx(0, abs=0.02)  # independent streams


def test_nothing_saturates_silently(ccd, run_cli, tmp_path):
    rad, t = _flat(ccd, 30000.0, (32, 32))  # twice the ADC range, beyond full well
    fr = simulate(rad, ccd, OPT, t, seed=0)
    assert fr.stats["clipped_adc_high_px"] == 32 * 32 == int((fr.dn == ccd.dn_max).sum())
    assert fr.stats["clipped_full_well_px"] > 0 and "warning" in fr.stats
    # a sensor whose full well comes first is counted at full well, and the electrons stop there
    small = dataclasses.replace(ccd, full_well_e=10000.0, blooming=False)
    fr = simulate(rad, small, OPT, t, seed=0)
    assert fr.stats["clipped_full_well_px"] == 32 * 32 and fr.electrons.max() == 10000.0
    # the CLI's .json truth carries the counts
    import json

    rc = run_cli(
        ["sensor", "flat", "sony_icx285al", "-o", str(tmp_path), "--radiance-w-m2-sr", "50", "--size", "16x16"]
    )
    assert rc == 0
    truth = json.loads((tmp_path / "flat.json").read_text())
    assert truth["frame"]["clipped_adc_high_px"] == 256
    assert truth["sensor"]["read_noise_e"] == 8.0 and truth["sensor"]["gain_dn_per_e"] == ccd.gain_dn_per_e


def test_dark_current_doubles_with_temperature(ccd):
    assert ccd.dark_current_at_temp() == pytest.approx(50.0, rel=1e-15)
    warm = dataclasses.replace(ccd, temperature_c=ccd.temperature_c + 2 * ccd.dark_doubling_c)
    assert warm.dark_current_at_temp() == pytest.approx(200.0, rel=1e-14)  # measured 2.8e-16
    dark = np.zeros((128, 128, 1), np.float32)
    fr = simulate(dark, warm, OPT, 1.0, seed=0)
    assert fr.stats["mean_electrons_e"] == pytest.approx(200.0, rel=0.01)
    assert fr.electrons.var() == pytest.approx(200.0, rel=0.05)  # its own shot noise


@pytest.mark.parametrize("temperature_offset_c", [0.0, 17.0, -9.0])
def test_dark_current_without_a_doubling_temperature_is_the_configured_one(ccd, temperature_offset_c):
    """dark_doubling_c = 0 turns the temperature dependence off (Janesick 2007 §7.2 with no
    doubling): the rate is dark_current_e_per_s at any temperature, and a dark frame's mean
    electrons are that rate times the exposure (found by a coverage probe: a 10 % error in this
    branch passed every sensor test)."""
    flat = dataclasses.replace(
        ccd, dark_doubling_c=0.0, dark_current_e_per_s=120.0, temperature_c=ccd.temperature_c + temperature_offset_c
    )
    assert flat.dark_current_at_temp() == 120.0
    assert noise.dark_current_rate(120.0, 60.0, 25.0, None) == 120.0
    fr = simulate(np.zeros((128, 128, 1), np.float32), flat, OPT, 0.5, seed=1)
    # 16384 Poisson(60) pixels: the mean's standard error is 0.06 e⁻ (1e-3 relative); 4e-3 is 4 of them
    assert fr.stats["mean_electrons_e"] == pytest.approx(60.0, rel=4e-3)


def test_negative_read_noise_is_not_clipped_before_the_adc(ccd):
    fr = simulate(np.zeros((128, 128, 1), np.float32), ccd, OPT, 1e-6, seed=0)
    below = (fr.dn < ccd.black_level_dn).mean()
    assert 0.4 < below < 0.6  # dark DN scatter symmetrically about the black level


def test_blooming_spills_along_columns_only(ccd):
    e = np.zeros((41, 41), np.float32)
    e[20, 20] = 5 * ccd.full_well_e
    out, n = noise.full_well(e, ccd.full_well_e, blooming=True)
    assert n == 1
    assert out[20, 20] == ccd.full_well_e
    assert out[19, 20] == ccd.full_well_e and out[21, 20] == ccd.full_well_e
    assert out[20, 19] == 0 and out[20, 21] == 0
    assert out.sum() == e.sum()  # charge conserved while it fits the spill range (whole full wells: exact)
    out2, _ = noise.full_well(e, ccd.full_well_e, blooming=False)
    assert out2.sum() == ccd.full_well_e
