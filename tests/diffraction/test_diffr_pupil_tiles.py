"""The tiled, spatially varying convolution (lenssim.diffraction.tiles): flux, seams, edges (a rendered
margin, no mirror)."""

from __future__ import annotations

import numpy as np
import pytest

from lenssim.diffraction import tiles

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


def _reference(padded, kernels, margin):
    """The tiled sum written out: each rendered pixel's light shared by the tent weights (over the
    frame, 1 beyond the outer centres) and spread by its tile's kernel, kept where it lands in the
    frame. ``padded``: (H + 2m_y, W + 2m_x, C)."""
    mx, my = margin
    hr, wr, nc = padded.shape
    h, w = hr - 2 * my, wr - 2 * mx
    ny, nx = len(kernels), len(kernels[0])
    wy, wx = tiles.tent_weights(h, ny, my), tiles.tent_weights(w, nx, mx)
    room = 20  # px beyond each edge for the kernels
    out = np.zeros((hr + 2 * room, wr + 2 * room, nc))
    for j in range(ny):
        for i in range(nx):
            for c in range(nc):
                k = kernels[j][i][c]
                ry, rx = k.shape[0] // 2, k.shape[1] // 2
                share = padded[..., c] * wy[j][:, None] * wx[i][None, :]
                for dy in range(-ry, ry + 1):
                    for dx in range(-rx, rx + 1):
                        out[room + dy : room + dy + hr, room + dx : room + dx + wr, c] += share * k[dy + ry, dx + rx]
    return out[room + my : room + my + h, room + mx : room + mx + w]


@pytest.mark.parametrize("grid, margin", [((3, 3), (0, 0)), ((4, 3), (5, 5)), ((8, 6), (3, 5))])
def test_the_tiles_equal_the_sum_written_out_and_light_leaves_the_frame(grid, margin):
    """Different kernels per tile on a frame rendered with a margin: the written-out sum (module
    docstring), to float32; a corner pixel keeps only the quarter of its kernel that lands inside
    the frame (no mirror)."""
    rng = np.random.default_rng(7)
    mx, my = margin
    img = rng.random((24 + 2 * my, 32 + 2 * mx, 2)).astype(np.float32)
    img[my, mx] += 30.0  # the frame's corner pixel
    ks = _kernels(rng, *grid, channels=2)
    out = tiles.convolve_tiled(img, ks, margin=margin)
    assert out.shape == (24, 32, 2)
    ref = _reference(img.astype(np.float64), ks, margin)
    assert np.abs(out - ref).max() < 1e-5 * np.abs(ref).max()
    point = np.zeros_like(img)
    point[my, mx] = 1.0
    kept = tiles.convolve_tiled(point, ks, margin=margin).astype(np.float64).sum(axis=(0, 1))
    expected = [k[k.shape[0] // 2 :, k.shape[1] // 2 :].sum() for k in ks[0][0]]
    np.testing.assert_allclose(kept, expected, rtol=1e-5)


def test_one_kernel_everywhere_with_its_radius_as_margin_is_the_linear_convolution():
    """With the same kernel in every tile the blend is exact: the frame of the linear convolution of
    the rendered area (zero beyond it), for any tile grid; a uniform rendered area stays uniform to
    the frame's last pixel."""
    from scipy.signal import fftconvolve

    rng = np.random.default_rng(3)
    y, x = np.mgrid[-4:5, -6:7]
    k = np.exp(-((x / 2.5) ** 2) - (y / 1.7) ** 2) * (1.0 + 0.3 * x / 6.0)  # not mirror-symmetric
    k /= k.sum()
    img = rng.random((48 + 8, 64 + 12, 2)).astype(np.float32)
    ref = np.stack([fftconvolve(img[..., c], k, mode="same")[4:-4, 6:-6] for c in range(2)], axis=-1)
    flat = np.ones((48 + 8, 64 + 12), np.float32)
    for grid in ((1, 1), (4, 3), (8, 6)):
        out = tiles.convolve_tiled(img, [[[k, k]] * grid[0]] * grid[1], margin=(6, 4))
        assert np.abs(out - ref).max() < 2e-6
        uniform = tiles.convolve_tiled(flat, [[k] * grid[0]] * grid[1], margin=(6, 4))
        assert np.abs(uniform - 1.0).max() < 1e-5


def test_a_constant_image_stays_nearly_constant_and_there_are_no_seams():
    """A uniform scene (rendered with a margin of the kernels' radius): unchanged with one kernel
    everywhere, to the last pixel; with mirror-symmetric kernels that
    differ per tile, off by at most the change of the kernels' mean |offset|
    over a tile spacing (the weights' slope jumps at the centres: Σ_t Δs_t/2·E_t|d|). A point
    moved across a tile boundary spreads by the weighted mix of the neighbouring kernels,
    continuously."""
    rng = np.random.default_rng(5)
    ks = _kernels(rng, 4, 3, channels=1)
    flat = np.ones((48 + 10, 64 + 10), np.float32)  # a uniform scene rendered with a 5 px margin
    sym = [[0.25 * (k[0] + k[0][::-1] + k[0][:, ::-1] + k[0][::-1, ::-1]) for k in row] for row in ks]
    same = tiles.convolve_tiled(flat, [[sym[0][0]] * 4] * 3, margin=(5, 5))
    assert np.abs(same - 1.0).max() < 1e-5

    def mean_abs(k, axis):
        r = k.shape[0] // 2
        d = np.abs(np.arange(-r, r + 1))
        return float((k.sum(axis=1 - axis) * d).sum())

    spread = [
        max(mean_abs(k, a) for row in sym for k in row) - min(mean_abs(k, a) for row in sym for k in row)
        for a in (0, 1)
    ]
    out = tiles.convolve_tiled(flat, sym, margin=(5, 5))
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
                    expected[20 - r : 20 + r + 1, u - r : u + r + 1] += w * k
        assert np.abs(out - expected).max() < 1e-6
        shifted = np.roll(out, -u, axis=1)
        if previous is not None:  # the shape changes by one pixel's share of the ramp at most
            assert np.abs(shifted - previous).max() <= 1.0 / 16 * max(k.max() for row in kern for k in row) + 1e-6
        previous = shifted


def test_a_plan_gives_the_same_image_and_a_kernel_wider_than_the_frame_works():
    """tiles.plan (the kernels' spectra, made once per frame and margin) gives the image made without
    one, bit for bit; a plan for another size is refused; a kernel wider than the frame keeps, of a
    source in the frame, what lands in the frame."""
    rng = np.random.default_rng(11)
    img = rng.random((24 + 4, 40 + 4, 3)).astype(np.float32)
    ks = _kernels(rng, 4, 3)
    plan = tiles.plan(24, 40, ks, 3, margin=(2, 2))
    np.testing.assert_array_equal(tiles.convolve_tiled(img, ks, plan), tiles.convolve_tiled(img, ks, margin=(2, 2)))
    with pytest.raises(ValueError):
        tiles.convolve_tiled(img[:20], ks, plan)
    y, x = np.mgrid[-15:16, -15:16]
    wide = np.exp(-(x * x + y * y) / 60.0)
    wide /= wide.sum()
    small = np.zeros((12, 16, 1), np.float32)
    small[5, 7] = 1.0
    out = tiles.convolve_tiled(small, [[[wide]] * 2] * 2)
    np.testing.assert_allclose(out[..., 0], wide[15 - 5 : 15 + 7, 15 - 7 : 15 + 9], atol=1e-6)
