"""The warp's two lane layouts (one lane per output pixel for a shared map, one per output value
for per-channel maps) compute the same values, bit for bit."""

import numpy as np
import pytest

from lenssim.rendering import engine

engine.configure_llvm()
dr = pytest.importorskip("drjit")

from lenssim.lens import warp  # noqa: E402


@pytest.mark.parametrize("ss", [1, 2, 3])
@pytest.mark.parametrize("C", [1, 3])
def test_per_pixel_lanes_equal_per_value_lanes(ss, C):
    xp = warp.dr_math("llvm")
    mod = xp.mod
    W, H = 23, 17
    Wi, Hi = ss * W + 9, ss * H + 9
    rng = np.random.default_rng(ss * 10 + C)
    ideal = rng.random((Hi, Wi, C), dtype=np.float32)
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    # a smooth, sheared, non-uniform map inside the ideal image
    qx = (ss * u + 4.0 + 0.3 * np.sin(0.2 * v) + 0.01 * u * v / ss).astype(np.float32).ravel()
    qy = (ss * v + 4.0 + 0.2 * np.cos(0.3 * u)).astype(np.float32).ravel()
    flat = mod.Float(ideal.ravel())
    per_pixel = warp._sample_footprint(flat, Hi, Wi, C, W, H, mod.Float(qx), mod.Float(qy), ss, xp, per_pixel=True)
    per_value = warp._sample_footprint(
        flat, Hi, Wi, C, W, H, mod.Float(np.repeat(qx, C)), mod.Float(np.repeat(qy, C)), ss, xp
    )
    a = np.stack([np.asarray(p) for p in per_pixel], -1).ravel()
    b = np.asarray(per_value)
    assert a.shape == b.shape == (W * H * C,)
    assert np.array_equal(a, b)
    assert np.ptp(b) > 0.1  # not a constant image: the comparison can fail
