"""The sensor as ordered stages: the built-in order, a stage defined here inserted by name, the checks on
a stage list, and the stages against the straight chain of physics calls they replaced (bit for bit)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenssim.base.errors import UserError
from lenssim.sensor import noise, readout, stages
from lenssim.sensor.config import STAGES
from lenssim.sensor.pipeline import Optics, simulate
from lenssim.sensor.preview import make_preview
from lenssim.sensor.radiometry import PLANCK_H, SPEED_OF_LIGHT_C, geometric_factor
from lenssim.sensor.response import response_for

LAM = 525e-9
OPT = Optics(2.0, 0.0, ((LAM - 0.5e-9, LAM + 0.5e-9),))


def test_default_order_is_the_physical_one():
    names = stages.DEFAULT_ORDER
    assert names == (
        "radiometry",
        "cfa",
        "qe",
        "photoelectrons",
        "prnu",
        "dark_current",
        "shot_noise",
        "full_well",
        "read_noise",
        "dsnu",
        "gain",
        "row_col_noise",
        "adc",
        "preview",
    )
    resolved = stages.resolve(names)
    ranks = [stages.GROUPS.index(s.group) for s in resolved]
    assert ranks == sorted(ranks)
    # every [stages] toggle of the sensor file switches exactly one stage; quantisation is the ADC's rounding
    toggles = [s.toggle for s in resolved if s.toggle]
    assert sorted(toggles + ["quantisation"]) == sorted(STAGES) and len(set(toggles)) == len(toggles)


class HotPixels(stages.SensorStep):
    """A test-only stage: adds ``charge_e`` to pixels drawn from its own temporal stream."""

    name, group, needs, makes = "hot_pixels", "charge_collection", ("electrons",), ("electrons",)
    STREAM, FRACTION, charge_e = 0x4850, 0.02, 500.0

    def apply(self, state, rng):
        hit = rng.temporal(self.STREAM).random(state.electrons.shape) < self.FRACTION
        state.electrons[hit] += np.float32(self.charge_e)
        state.stats["hot_pixels"] = int(hit.sum())


@pytest.fixture
def hot_pixels(monkeypatch):
    monkeypatch.setitem(stages.REGISTRY, HotPixels.name, HotPixels())
    order = list(stages.DEFAULT_ORDER)
    order.insert(order.index("full_well") + 1, HotPixels.name)
    return order


def test_a_stage_defined_here_is_inserted_by_name(ccd, hot_pixels):
    rad = np.full((64, 48, 1), 0.02, np.float32)
    base = simulate(rad, ccd, OPT, 0.005, seed=3, frame_index=2)
    hot = simulate(rad, ccd, OPT, 0.005, seed=3, frame_index=2, stages=hot_pixels)
    hit = np.random.default_rng([3, 2, noise._TEMPORAL_TAG, HotPixels.STREAM, 0]).random(rad.shape[:2]) < 0.02
    assert 20 < hit.sum() < 110 and hot.stats["hot_pixels"] == int(hit.sum())
    assert np.array_equal(hot.electrons, base.electrons + np.where(hit, np.float32(500.0), np.float32(0)))
    # every other stage drew the same numbers: pixels it did not hit are bit-identical
    assert np.array_equal(hot.dn[~hit], base.dn[~hit])
    step = hot.dn[hit].astype(float) - base.dn[hit]
    assert np.abs(step - ccd.gain_dn_per_e * 500.0).max() <= 1.0  # K·q, ±1 DN of rounding
    # the stage's numbers come from the frame's RNG: same (seed, frame) → same frame, another frame → other pixels
    again = simulate(rad, ccd, OPT, 0.005, seed=3, frame_index=2, stages=hot_pixels)
    assert np.array_equal(again.dn, hot.dn)
    other = simulate(rad, ccd, OPT, 0.005, seed=3, frame_index=5, stages=hot_pixels)
    assert other.stats["hot_pixels"] != hot.stats["hot_pixels"] or not np.array_equal(other.dn, hot.dn)
    # its part of the truth comes after the built-in statistics
    assert "warning" not in base.stats and list(hot.stats) == [*base.stats, "hot_pixels"]


@pytest.mark.parametrize(
    "names, fragment",
    [
        (["radiometry", "qe", "photoelectrons", "gain", "adc", "hot_pixel"], "did you mean 'hot_pixels'"),
        ([*stages.DEFAULT_ORDER, "hot_pixels"], "cannot come after a data_processing stage"),
        (["radiometry", "cfa", "qe", "photoelectrons", "gain", "adc", "full_well"], "cannot come after"),
        (["radiometry", "photoelectrons", "gain", "adc"], "needs response"),
        (["radiometry", "qe", "qe", "photoelectrons", "gain", "adc"], "listed twice"),
        (["radiometry", "qe", "photoelectrons", "gain"], "make no dn"),
    ],
)
def test_bad_stage_lists_are_refused_naming_the_stage(ccd, hot_pixels, names, fragment):
    with pytest.raises(UserError, match=fragment):
        simulate(np.ones((4, 4, 1), np.float32), ccd, OPT, 0.01, stages=names)


def test_a_shorter_list_runs_only_its_stages(ccd):
    """Without the noise stages the electrons are the camera equation's mean, exactly as photoelectrons made it."""
    rad = np.full((8, 8, 1), 0.02, np.float32)
    fr = simulate(rad, ccd, OPT, 0.005, stages=["radiometry", "qe", "photoelectrons", "gain", "adc"])
    assert np.all(fr.electrons == fr.electrons[0, 0]) and fr.preview is None
    assert fr.electrons[0, 0] == fr.stats["mean_photoelectrons_e"]  # the mean of equal float32 values
    assert "clipped_full_well_px" not in fr.stats and "dark_signal_e" not in fr.stats  # stages not listed say nothing
    assert np.array_equal(fr.dn, np.rint(fr.electrons * np.float32(ccd.gain_dn_per_e) + np.float32(ccd.black_level_dn)))


def _chain(radiance, cfg, optics, t, seed, frame_index):
    """The sensor as the straight chain of physics calls it was before the stages (lenssim 2026-12), for
    the bit-for-bit comparison below."""
    h, w, c = radiance.shape
    m = response_for(cfg, optics, c)
    if cfg.stage("radiometry"):
        g = geometric_factor(optics.f_number, optics.magnification, cfg.pixel_area_m2, cfg.fill_factor, t)
    else:  # the input is photons per pixel: undo the λ/(hc) per channel
        g = 1.0
        lam = np.array([0.5 * (lo + hi) for lo, hi in optics.channel_bands_m][:c])
        m = m * (PLANCK_H * SPEED_OF_LIGHT_C / lam)[None, :]
    mg = (m * g).astype(np.float32)
    if cfg.is_colour and cfg.stage("cfa"):
        e = np.empty((h, w), np.float32)
        block = np.array([["RGB".index(ch) for ch in cfg.cfa[:2]], ["RGB".index(ch) for ch in cfg.cfa[2:]]])
        for dy in (0, 1):
            for dx in (0, 1):
                row, sub = mg[block[dy, dx]], radiance[dy::2, dx::2]
                acc = sub[..., 0] * row[0]
                for j in range(1, c):
                    acc += sub[..., j] * row[j]
                e[dy::2, dx::2] = acc
    elif mg.shape[0] == 1:
        e = radiance[..., 0] * mg[0, 0]
        for j in range(1, c):
            e += radiance[..., j] * mg[0, j]
    else:
        e = (radiance.reshape(-1, c) @ mg.T).reshape(h, w, mg.shape[0])
    stats = {
        "mean_photoelectrons_e": float(e.mean(dtype=np.float64)),
        "clipped_full_well_px": 0,
        "dark_signal_e": cfg.dark_current_at_temp() * t if cfg.stage("dark_current") else 0.0,
    }

    def per_px(p):
        return p if e.ndim == 2 else p[..., None]

    if cfg.stage("prnu") and cfg.prnu > 0:
        e *= per_px(noise.prnu_gain(cfg.seed, (h, w), cfg.prnu))
    if cfg.stage("dark_current") and cfg.dark_current_at_temp():
        e += np.float32(cfg.dark_current_at_temp() * t)
    if cfg.stage("shot_noise"):
        e = noise.shot_noise(e, seed, frame_index)
    if cfg.stage("full_well"):
        e, stats["clipped_full_well_px"] = noise.full_well(e, cfg.full_well_e, cfg.blooming)
    sig = e.copy()
    if cfg.stage("read_noise") and cfg.read_noise_e > 0:
        sig += readout.read_noise(sig.shape, cfg.read_noise_e, seed, frame_index)
    if cfg.stage("dsnu") and cfg.dsnu_e > 0:
        sig += per_px(noise.dsnu_offset(cfg.seed, (h, w), cfg.dsnu_e))
    pat = (
        readout.row_column_pattern(cfg.seed, (h, w), cfg.row_noise_dn, cfg.col_noise_dn)
        if cfg.stage("row_col_noise")
        else None
    )
    y = readout.to_dn(sig, cfg.gain_dn_per_e, cfg.black_level_dn, pat)
    dn, stats["clipped_adc_high_px"], stats["clipped_adc_low_px"] = readout.quantise(
        y.astype(np.float64) if cfg.bit_depth > 24 else y, cfg.bit_depth, cfg.stage("quantisation")
    )
    stats |= {"mean_electrons_e": float(e.mean(dtype=np.float64)), "mean_dn": float(dn.mean(dtype=np.float64))}
    return dn, e, make_preview(dn, cfg, optics, c), stats


@pytest.mark.parametrize("which", ["ccd", "cmos"])
@pytest.mark.parametrize(
    "off", [(), ("radiometry",), ("qe",), ("cfa",), ("prnu", "dsnu"), ("shot_noise",), ("quantisation", "full_well")]
)
def test_stages_reproduce_the_chain_bit_for_bit(request, which, off):
    cfg = request.getfixturevalue(which)
    cfg = dataclasses.replace(cfg, row_noise_dn=0.6, col_noise_dn=0.3, stages={s: s not in off for s in STAGES})
    rng = np.random.default_rng(9)
    rad = rng.uniform(0, 0.05, (30, 44, 3)).astype(np.float32)
    rad[4:8, 6:9] = 60.0  # saturated and blooming pixels
    t = 0.004 if "radiometry" not in off else 1.0
    if "radiometry" in off:
        rad *= np.float32(4000.0)  # photons per pixel
    fr = simulate(rad, cfg, Optics(2.8), t, seed=12, frame_index=4)
    dn, e, pv, stats = _chain(rad, cfg, Optics(2.8), t, 12, 4)
    assert fr.dn.dtype == dn.dtype and np.array_equal(fr.dn, dn)
    assert np.array_equal(fr.electrons, e) and np.array_equal(fr.preview, pv)
    assert {k: fr.stats[k] for k in stats} == stats
    assert stats["clipped_adc_high_px"] > 0 and ("full_well" in off or stats["clipped_full_well_px"] > 0)
