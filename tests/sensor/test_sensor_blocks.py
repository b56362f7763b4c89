"""The sensor's row bands (lenssim.sensor.blocks): the same bytes on one thread or several, the fused
and chunked forms equal to the whole-array operations they replace, the preview equal to its definition."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenssim.base.srgb import srgb_8bit
from lenssim.sensor import blocks, demosaic, noise
from lenssim.sensor import stages as stages_mod
from lenssim.sensor.pipeline import Optics, simulate
from lenssim.sensor.preview import make_preview
from lenssim.sensor.response import response_for

SHAPE = (520, 512)  # 266 240 px: above blocks.PARALLEL_MIN_PIXELS and noise.PATTERN_BLOCK_MIN_PIXELS, 3 blocks


def _radiance(level):
    rng = np.random.default_rng(4)
    rad = rng.uniform(0.2 * level, level, (*SHAPE, 3)).astype(np.float32)
    rad[10:14, 20:23] = 80 * level  # blooming, clipped pixels
    return rad


@pytest.mark.parametrize("which, level", [("ccd", 0.02), ("cmos", 0.5)])
def test_one_thread_and_several_give_the_same_frame(request, monkeypatch, which, level):
    cfg = dataclasses.replace(request.getfixturevalue(which), row_noise_dn=0.5, col_noise_dn=0.4, blooming=True)
    rad = _radiance(level)
    stages_mod._pattern.cache_clear()
    monkeypatch.setattr(blocks, "workers", lambda: 2)
    monkeypatch.setattr(blocks, "_POOL", None)
    two = simulate(rad, cfg, Optics(2.8), 0.004, seed=5, frame_index=3)
    stages_mod._pattern.cache_clear()
    monkeypatch.setattr(blocks, "workers", lambda: 1)
    one = simulate(rad, cfg, Optics(2.8), 0.004, seed=5, frame_index=3)
    assert two.stats["clipped_full_well_px"] > 0 and two.stats["clipped_adc_high_px"] > 0
    assert np.array_equal(one.dn, two.dn) and np.array_equal(one.electrons, two.electrons)
    assert np.array_equal(one.preview, two.preview) and one.stats == two.stats


def test_fused_and_chunked_noise_equal_the_whole_array_forms(monkeypatch):
    mean = np.random.default_rng(1).uniform(0, 400, SHAPE).astype(np.float32)
    mean[:3] = np.float32(3.5)  # the small-mean sampler too
    chunked = noise.poisson_counts(mean, 7, 2)
    same = mean.copy()
    noise.poisson_counts(same, 7, 2, out=same)
    monkeypatch.setattr(noise, "CHUNK_ROWS", 10**6)  # one draw per block
    whole = noise.poisson_counts(mean, 7, 2)
    assert np.array_equal(chunked, whole) and np.array_equal(same, whole)
    assert whole.var() > 1000 and not np.array_equal(whole, noise.poisson_counts(mean, 7, 3))
    fused = noise.add_gaussian(np.empty_like(mean), mean, 2.5, 7, 2)
    assert np.array_equal(fused, mean + noise.gaussian(SHAPE, 2.5, 7, 2))
    assert np.std(fused - mean) == pytest.approx(2.5, rel=0.01)


def test_large_fixed_patterns_are_drawn_in_blocks_with_the_configured_statistics():
    p = noise.fixed_pattern(3, SHAPE, noise.TAG_PRNU, 0.02)
    assert abs(p.mean(dtype=np.float64)) < 1e-9 and p.std(dtype=np.float64) == pytest.approx(0.02, rel=1e-6)
    assert np.array_equal(p, noise.fixed_pattern(3, SHAPE, noise.TAG_PRNU, 0.02))
    # block 0 is the old single stream's first rows, up to the normalisation (an affine map)
    first = np.random.default_rng([3, *SHAPE, noise.TAG_PRNU]).standard_normal(SHAPE, dtype=np.float32)
    assert np.corrcoef(p[:256].ravel(), first[:256].ravel())[0, 1] > 1 - 1e-6
    assert abs(np.corrcoef(p[256:512].ravel(), first[256:512].ravel())[0, 1]) < 0.02  # a block of its own
    small = noise.fixed_pattern(3, (256, 512), noise.TAG_PRNU, 0.02)  # one block: the single stream
    ref = np.random.default_rng([3, 256, 512, noise.TAG_PRNU]).standard_normal((256, 512), dtype=np.float32)
    ref -= ref.mean(dtype=np.float64)
    ref *= np.float32(0.02 / ref.std(dtype=np.float64))
    assert np.array_equal(small, ref)


@pytest.mark.parametrize("method, cfa", [("malvar", "RGGB"), ("malvar", "GBRG"), ("bilinear", "BGGR")])
def test_preview_is_demosaic_then_matrix_then_srgb(cmos, method, cfa):
    cfg = dataclasses.replace(cmos, demosaic=method, cfa=cfa)
    dn = np.random.default_rng(2).integers(0, 1 << cmos.bit_depth, (203, 300)).astype(np.uint16)
    e = (dn.astype(np.float32) - np.float32(cfg.black_level_dn)) / np.float32(cfg.gain_dn_per_e)
    cam = demosaic.demosaic(e, cfa, method)
    m = response_for(cfg, Optics(4.0), 3)
    sat = float(np.float32(cfg.saturation_capacity_e))
    minv = (np.linalg.inv(m) * float(m.sum(axis=1).max()) / sat).astype(np.float32)
    ref = np.empty((203, 300, 3), np.uint8)
    for c in range(3):
        lin = cam[..., 0] * minv[c, 0]
        lin += cam[..., 1] * minv[c, 1]
        lin += cam[..., 2] * minv[c, 2]
        ref[..., c] = srgb_8bit(lin)
    got = make_preview(dn, cfg, Optics(4.0))
    assert np.array_equal(got, ref) and 50 < got.std() < 128
