"""Stage 5 (CFA, demosaic, preview) and the output files (value = DN, EXR electrons, DNG)."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from lenssim.base import exr, raw
from lenssim.base.errors import UserError
from lenssim.sensor import cfa, demosaic, io
from lenssim.sensor.pipeline import Optics, simulate


@pytest.mark.parametrize("pattern", cfa.PATTERNS)
def test_mosaic_keeps_each_sites_colour(pattern):
    img = np.zeros((4, 6, 3), np.float32)
    for c in range(3):
        img[..., c] = c + 1
    raw = cfa.mosaic(img, pattern)
    names = "RGB"
    for dy in (0, 1):
        for dx in (0, 1):
            assert np.all(raw[dy::2, dx::2] == names.index(pattern[2 * dy + dx]) + 1)


@pytest.mark.parametrize("pattern", cfa.PATTERNS)
@pytest.mark.parametrize("method", demosaic.METHODS)
def test_demosaic_exact_on_constant_and_linear_images(pattern, method):
    """Both methods reproduce linear images exactly away from the border: bilinear's neighbour means of a
    linear function are its centre value, and Malvar's Laplacian corrections (each kernel's weights on
    the known channel sum to zero with zero first moments) vanish. Measured: ≤ 1.9e-6 (float32 of
    values up to 8, 4 ulp)."""
    yy, xx = np.mgrid[0:32, 0:40].astype(np.float32)
    for img in (
        np.stack([3 + 0 * xx, 2 + 0.1 * xx + 0.05 * yy, 7 - 0.02 * xx], -1),
        np.stack([1 + 0.03 * xx - 0.02 * yy, 2 + 0.1 * xx + 0.05 * yy, 7 - 0.02 * xx + 0.04 * yy], -1),
    ):
        img = img.astype(np.float32)
        out = demosaic.demosaic(cfa.mosaic(img, pattern), pattern, method)
        assert np.abs(out - img)[3:-3, 3:-3].max() < 6e-6
    # a quadratic image is not linear: the check can fail (both methods are 0.02 off, measured)
    curved = np.stack([(xx - 20) ** 2 / 100, 2 + 0 * xx, (yy - 16) ** 2 / 50], -1).astype(np.float32)
    out = demosaic.demosaic(cfa.mosaic(curved, pattern), pattern, method)
    assert np.abs(out - curved)[3:-3, 3:-3].max() > 0.01


@pytest.mark.parametrize("pattern", cfa.PATTERNS)
def test_demosaic_matches_colour_demosaicing(pattern):
    cd = pytest.importorskip("colour_demosaicing")
    rng = np.random.default_rng(1)
    img = rng.random((48, 64, 3)).astype(np.float32)
    raw = cfa.mosaic(img, pattern)
    # colour-demosaicing mirrors the border with the edge pixel repeated (scipy's "reflect"), which
    # shifts the Bayer phase; lenssim does not (reflect-101): they agree from the kernels' radius inwards
    ours, ref = demosaic.malvar(raw, pattern), cd.demosaicing_CFA_Bayer_Malvar2004(raw, pattern)
    assert np.abs(ours - ref)[2:-2, 2:-2].max() < 1e-6  # measured 1.9e-7 to 2.3e-7 on values in [0, 1)
    ours, ref = demosaic.bilinear(raw, pattern), cd.demosaicing_CFA_Bayer_bilinear(raw, pattern)
    assert np.abs(ours - ref)[1:-1, 1:-1].max() < 3e-7  # measured 7.5e-8


def test_malvar_beats_bilinear_on_a_natural_like_image():
    yy, xx = np.mgrid[0:128, 0:128].astype(np.float32)
    lum = 0.5 + 0.4 * np.sin(xx / 3.1) * np.cos(yy / 4.3)
    img = np.stack([lum * 0.9, lum, lum * 0.7], -1).astype(np.float32)  # correlated channels
    raw = cfa.mosaic(img, "RGGB")
    e_b = np.abs(demosaic.bilinear(raw, "RGGB") - img)[4:-4, 4:-4].mean()
    e_m = np.abs(demosaic.malvar(raw, "RGGB") - img)[4:-4, 4:-4].mean()
    assert e_m < 0.8 * e_b


def test_preview_is_white_balanced_srgb(cmos):
    """A neutral flat field comes out grey in the preview (white balance + colour correction)."""
    rad = np.full((64, 64, 3), 0.5, np.float32)
    fr = simulate(rad, cmos, Optics(4.0), 0.01, seed=0)
    assert fr.dn.shape == (64, 64) and fr.preview.shape == (64, 64, 3) and fr.preview.dtype == np.uint8
    rgb = fr.preview[4:-4, 4:-4].reshape(-1, 3).mean(0)
    assert 40 < rgb.mean() < 250
    assert np.ptp(rgb) < 0.03 * rgb.mean(), rgb
    # without the CFA stage each pixel has all three colours
    cfg3 = type(cmos)(**{**cmos.__dict__, "stages": dict(cmos.stages, cfa=False)})
    assert simulate(rad, cfg3, Optics(4.0), 0.01).dn.shape == (64, 64, 3)


def test_raw_files_hold_dn_unscaled(tmp_path, ccd, cmos):
    rad = np.full((24, 32, 3), 0.01, np.float32)
    for cfg in (ccd, cmos):
        fr = simulate(rad, cfg, Optics(2.0), 0.01, seed=4)
        truth = io.write_frame(tmp_path / cfg.name, fr, cfg, dng=True)
        for key in ("raw_png", "raw_tiff"):
            back = raw.read_raw(tmp_path / truth["files"][key])
            assert back.dtype == np.uint16 and np.array_equal(back, fr.dn)
        channels, _ = exr.read_exr(tmp_path / truth["files"]["electrons_exr"])
        assert np.array_equal(channels["electrons"], fr.electrons)
        assert json.loads((tmp_path / f"{cfg.name}.json").read_text())["sensor"]["name"] == cfg.name
        import tifffile

        with tifffile.TiffFile(tmp_path / truth["files"]["dng"]) as t:
            page = t.pages[0]
            assert np.array_equal(page.asarray(), fr.dn)
            assert bytes(page.tags["DNGVersion"].value) == bytes((1, 4, 0, 0))
            assert page.tags["WhiteLevel"].value == cfg.dn_max
        if shutil.which("dcraw"):  # a raw developer opens it and reads the same numbers
            out = subprocess.run(
                ["dcraw", "-i", "-v", str(tmp_path / truth["files"]["dng"])], capture_output=True, text=True
            )
            assert out.returncode == 0 and f"lenssim {cfg.name}" in out.stdout
            if cfg.is_colour:
                assert "RG/GB" in out.stdout


def test_deep_adc_writes_uint32_tiff(tmp_path, ccd):
    import dataclasses

    cfg = dataclasses.replace(ccd, bit_depth=20, gain_dn_per_e=20.0)
    fr = simulate(np.full((8, 8, 1), 0.05, np.float32), cfg, Optics(2.0, 0, ((520e-9, 530e-9),)), 0.01)
    assert fr.dn.dtype == np.uint32 and fr.dn.max() > 65535
    raw.write_raw_tiff(tmp_path / "deep.tiff", fr.dn)
    assert np.array_equal(raw.read_raw(tmp_path / "deep.tiff"), fr.dn)
    with pytest.raises(UserError, match="raw PNG holds at most 16 bits; write TIFF for deeper ADCs"):
        raw.write_raw_png(tmp_path / "deep.png", fr.dn)
