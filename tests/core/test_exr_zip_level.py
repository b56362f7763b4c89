"""``render.exr_zip_level``: the deflate level of the zip EXR codec, set through OpenEXR's C
function ``exr_set_default_zip_compression_level``. Level 9 writes a smaller file than level 1 with
the same pixels; the default (4) writes the bytes OpenEXR writes by itself; a level never leaks
into a later write; the scene key is checked (0..9)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenssim import scene as scene_mod
from lenssim.base import exr
from lenssim.base.errors import ConfigError
from lenssim.frame.pipeline import write_outputs
from lenssim.frame.result import FrameResult


def _image() -> np.ndarray:
    """512×512 float32 like a rendered target: 32-px squares of 0.1 and 0.9 plus a slow ramp in
    steps of 0.001 (deflate finds long matches; full-mantissa noise would leave little to gain)."""
    yy, xx = np.mgrid[0:512, 0:512].astype(np.float32)
    squares = np.float32(0.1) + np.float32(0.8) * (((xx // 32) + (yy // 32)) % 2)
    return squares + np.float32(0.001) * np.round(np.sin(xx / 50) * 8).astype(np.float32)


def _write(path, level=None, codec="zip"):
    img = _image()
    if level is None:
        exr.write_exr(path, {"Y": img}, compression=codec)
    else:
        exr.write_exr(path, {"Y": img}, compression=codec, zip_level=level)
    return path


@pytest.mark.parametrize("codec", ["zip", "zips"])
def test_level_9_is_smaller_than_level_1_with_the_same_pixels(tmp_path, codec):
    fast, small = _write(tmp_path / "l1.exr", 1, codec), _write(tmp_path / "l9.exr", 9, codec)
    # measured: zip 21 426 vs 36 850 bytes, zips 230 962 vs 249 906
    assert small.stat().st_size < (0.8 if codec == "zip" else 0.97) * fast.stat().st_size
    for path in (fast, small):
        channels, _ = exr.read_exr(path)
        assert np.array_equal(channels["Y"], _image())


def test_default_level_is_openexrs_own_and_does_not_leak(tmp_path):
    import OpenEXR

    default = _write(tmp_path / "default.exr").read_bytes()
    _write(tmp_path / "l9.exr", 9)
    assert _write(tmp_path / "again.exr").read_bytes() == default  # the 9 did not stay
    exr._set_zip_level(OpenEXR, -1)  # OpenEXR's own default, as before lenssim set any level
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"Y": _image()}).write(
        str(tmp_path / "binding.exr")
    )
    assert (tmp_path / "binding.exr").read_bytes() == default


def test_other_codecs_ignore_the_level(tmp_path):
    assert _write(tmp_path / "a.exr", 1, "piz").read_bytes() == _write(tmp_path / "b.exr", 9, "piz").read_bytes()


#: A small scene the loader takes: a camera with its pose and focal length, a constant light.
SCENE = (
    '[[lights]]\ntype = "constant"\nradiance = 1.0\n'
    "[camera]\nresolution = [8, 8]\nfx_px = 8.0\nposition = [0, 0, -1]\nlook_at = [0, 0, 0]\n"
)


def test_scene_key_is_checked(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENE + "[render]\nexr_zip_level = 9\n")
    assert scene_mod.load(path).render.exr_zip_level == 9
    path.write_text(SCENE)
    assert scene_mod.load(path).render.exr_zip_level == exr.DEFAULT_ZIP_LEVEL == 4
    for bad in ("12", "-1", "2.5", '"max"'):
        path.write_text(SCENE + f"[render]\nexr_zip_level = {bad}\n")
        with pytest.raises(ConfigError, match="render.exr_zip_level"):
            scene_mod.load(path)


def test_write_outputs_applies_the_scene_level(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENE)
    settings = scene_mod.load(path).render
    cam = {"K": np.eye(3), "R": np.eye(3), "t": np.zeros(3), "P": np.eye(3, 4).tolist(), "model": "pinhole"}
    frame = FrameResult(image=np.repeat(_image()[..., None], 3, axis=2), truth={"camera": cam})
    sizes = {}
    for level in (1, 9):
        out = tmp_path / f"l{level}"
        out.mkdir()
        write_outputs(frame, out, "f", dataclasses.replace(settings, outputs=("exr",), exr_zip_level=level))
        sizes[level] = (out / "f.exr").stat().st_size
    assert sizes[9] < 0.8 * sizes[1]
