"""The tiled, spatially varying convolution (lenssim.diffraction.tiles): flux, seams, edges."""

from __future__ import annotations

import numpy as np
import pytest

from lenssim.diffraction import convolve, tiles

pytest.importorskip("scipy")


def _kernels(rng, nx, ny, channels=3):
    out = []
    for _ in range(ny):
        row = []
        for _ in range(nx):
            ks = []
            for _ in range(channels):
                r = int(rng.integers(0, 6))
                k = rng.random((2 * r + 1, 2 * r + 1)) ** 3
                ks.append(k / k.sum())
            row.append(ks)
        out.append(row)
    return out


@pytest.mark.parametrize("grid", [(1, 1), (3, 3), (4, 3), (8, 6)])
def test_the_weights_are_a_partition_of_unity(grid):
    nx, ny = grid
    for size, count in ((64, nx), (48, ny)):
        w = tiles.tent_weights(size, count)
        np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-12)
        assert w.min() >= 0.0
        # each weight is 1 at its own centre (the centres are pixel positions here: sizes divide)
        if count > 1:
            assert np.all(np.abs(np.diff(w, axis=1)) <= 1.0 / (size / count) + 1e-12)  # linear ramps, no jumps


@pytest.mark.parametrize("grid", [(3, 3), (4, 3), (8, 6)])
def test_flux_is_kept_with_different_kernels_per_tile(grid):
    rng = np.random.default_rng(7)
    img = rng.random((48, 64, 3)).astype(np.float32)
    img[0, 0] += 30.0      # a bright corner and an edge point: their light folds back in
    img[24, -1] += 40.0
    out = tiles.convolve_tiled(img, _kernels(rng, *grid))
    rel = np.abs(out.astype(np.float64).sum(axis=(0, 1)) - img.astype(np.float64).sum(axis=(0, 1))) / img.sum(axis=(0, 1))
    assert rel.max() < 1e-6  # measured 3e-9 (float32)


def test_one_kernel_everywhere_is_the_plain_mirror_convolution():
    """With the same (mirror-symmetric) kernel in every tile the blend is exact: the result equals
    lenssim.diffraction.convolve.convolve_kernels, for any tile grid."""
    rng = np.random.default_rng(3)
    img = rng.random((48, 64, 2)).astype(np.float32)
    y, x = np.mgrid[-4:5, -6:7]
    k = np.exp(-(x / 2.5) ** 2 - (y / 1.7) ** 2)
    k /= k.sum()
    ref = convolve.convolve_kernels(img, [k, k])
    for grid in ((1, 1), (4, 3), (8, 6)):
        out = tiles.convolve_tiled(img, [[[k, k]] * grid[0]] * grid[1])
        assert np.abs(out - ref).max() < 2e-6


def test_a_constant_image_stays_nearly_constant_and_there_are_no_seams():
    """A uniform image: unchanged with one kernel everywhere; with mirror-symmetric kernels that
    differ per tile, off by at most the change of the kernels' mean |offset|
    over a tile spacing (the weights' slope jumps at the centres: Σ_t Δs_t/2·E_t|d|). A point
    moved across a tile boundary spreads by the weighted mix of the neighbouring kernels,
    continuously."""
    rng = np.random.default_rng(5)
    ks = _kernels(rng, 4, 3, channels=1)
    flat = np.ones((48, 64), np.float32)
    # mirror-symmetric kernels (the mirror edges then are the scene's mirror image beyond the frame)
    sym = [[0.25 * (k[0] + k[0][::-1] + k[0][:, ::-1] + k[0][::-1, ::-1]) for k in row] for row in ks]
    same = tiles.convolve_tiled(flat, [[sym[0][0]] * 4] * 3)
    assert np.abs(same - 1.0).max() < 1e-5

    def mean_abs(k, axis):
        r = k.shape[0] // 2
        d = np.abs(np.arange(-r, r + 1))
        return float((k.sum(axis=1 - axis) * d).sum())
    spread = [max(mean_abs(k, a) for row in sym for k in row) - min(mean_abs(k, a) for row in sym for k in row)
              for a in (0, 1)]
    out = tiles.convolve_tiled(flat, sym)
    bound = spread[1] / 16.0 + spread[0] / 16.0  # tile spacings: 64/4 and 48/3 px
    assert np.abs(out - 1.0).max() <= bound + 1e-5
    kern = [[k[0] for k in row] for row in ks]
    wx = tiles.tent_weights(64, 4)
    previous = None
    for u in range(10, 30):  # across the boundary between tile columns 0 and 1 (at u = 16)
        img = np.zeros((48, 64), np.float32)
        img[20, u] = 1.0
        out = tiles.convolve_tiled(img, kern)
        expected = np.zeros((48, 64))
        wy = tiles.tent_weights(48, 3)[:, 20]
        for j in range(3):
            for i in range(4):
                w = wx[i, u] * wy[j]
                if w:
                    k = kern[j][i]
                    r = k.shape[0] // 2
                    expected[20 - r:20 + r + 1, u - r:u + r + 1] += w * k
        assert np.abs(out - expected).max() < 1e-6
        shifted = np.roll(out, -u, axis=1)
        if previous is not None:  # the shape changes by one pixel's share of the ramp at most
            assert np.abs(shifted - previous).max() <= 1.0 / 16 * max(k.max() for row in kern for k in row) + 1e-6
        previous = shifted


def test_a_plan_gives_the_same_image_and_a_kernel_wider_than_the_frame_folds():
    """tiles.plan (the kernels' spectra, made once per image size) gives the image made without
    one, bit for bit; a plan for another size is refused; a kernel wider than the frame (margin >
    height) still keeps the flux (the repeated-reflection fold) and equals the plain mirror
    convolution."""
    rng = np.random.default_rng(11)
    img = rng.random((24, 40, 3)).astype(np.float32)
    ks = _kernels(rng, 4, 3)
    plan = tiles.plan(24, 40, ks, 3)
    np.testing.assert_array_equal(tiles.convolve_tiled(img, ks, plan), tiles.convolve_tiled(img, ks))
    with pytest.raises(ValueError):
        tiles.convolve_tiled(img[:20], ks, plan)
    y, x = np.mgrid[-15:16, -15:16]
    wide = np.exp(-(x * x + y * y) / 60.0)
    wide /= wide.sum()
    small = img[:12, :16, :1]
    out = tiles.convolve_tiled(small, [[[wide]] * 2] * 2)
    assert abs(float(out.sum(dtype=np.float64)) / float(small.sum(dtype=np.float64)) - 1.0) < 1e-6
    assert np.abs(out - convolve.convolve_kernels(small, [wide])).max() < 2e-6
