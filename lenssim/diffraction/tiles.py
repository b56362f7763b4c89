"""A spatially varying PSF as tiles: one kernel per tile centre, blended by a partition of unity.

The frame (H, W) is cut into ``nx × ny`` equal tiles; tile (i, j) has its kernel k_ij, the PSF
of the field point at its centre (c_x,i, c_y,j) = ((i + ½)·W/nx − ½, (j + ½)·H/ny − ½) in
pixel coordinates. Each source pixel's light is shared among the tiles by bilinear weights
w_ij(x, y) = t_i(x)·s_j(y), the tents between neighbouring centres (clamped to 1 beyond the
outer centres), which sum to 1 everywhere (a partition of unity), and each share is spread by
that tile's kernel:

    out = Σ_ij k_ij ⊛ (w_ij · image)

— the PSF belongs to the *source* point, so the total flux is kept exactly (each kernel sums to
1, the weights to 1), and the result is continuous across tile boundaries (the weights are):
no seams, the PSF varying linearly between centres (Nagy & O'Leary, "Restoring images degraded by
spatially variant blur", SIAM J. Sci. Comput. 19 (1998) 1063, the piecewise-constant PSF
interpolated). Each term is a linear FFT convolution of the weight's support (the tiles around
the centre) grown by the kernel's radius; light carried beyond the frame's edge is folded back,
mirrored at the edge it crossed (:mod:`lenssim.diffraction.convolve`'s "mirror" edges), so no
light is lost at the frame's edges either.

Arrays: (H, W) or (H, W, C), axis 0 = y (rows); kernels odd-sided, centred.
"""

from __future__ import annotations

import numpy as np


def tile_centres(size: int, count: int) -> np.ndarray:
    """Pixel coordinates (count,) of the tile centres along an axis of ``size`` pixels (the
    centre of pixel 0 at 0)."""
    return (np.arange(count) + 0.5) * size / count - 0.5


def tent_weights(size: int, count: int) -> np.ndarray:
    """(count, size) weights of each tile along one axis: linear between neighbouring centres,
    1 beyond the outer ones; each column sums to 1."""
    x = np.arange(size, dtype=np.float64)
    if count == 1:
        return np.ones((1, size))
    c = tile_centres(size, count)
    pos = np.clip(np.interp(x, c, np.arange(count)), 0, count - 1)
    w = np.zeros((count, size))
    lo = np.minimum(np.floor(pos).astype(int), count - 2)
    frac = pos - lo
    w[lo, np.arange(size)] = 1.0 - frac
    w[lo + 1, np.arange(size)] += frac
    return w


def _fold_axis(full: np.ndarray, start: int, size: int, axis: int) -> np.ndarray:
    """Fold the part of ``full`` (whose index 0 along ``axis`` sits at frame coordinate
    ``start``) outside [0, size) back into it, mirrored at the edge it crossed (half-sample:
    coordinate −1 → 0, size → size − 1); returns the (…, size, …) frame-sized array."""
    full = np.moveaxis(full, axis, 0)
    n = full.shape[0]
    below, above = max(0, -start), max(0, start + n - size)
    out = np.zeros((size,) + full.shape[1:], full.dtype)
    if below <= size and above <= size and start < size and start + n > 0:
        lo, hi = max(0, start), min(size, start + n)
        out[lo:hi] += full[lo - start:hi - start]
        if below:
            out[:below] += full[below - 1::-1] if below < n else full[::-1][-below:]
        if above:
            out[size - above:] += full[n - above:][::-1]
    else:  # a kernel wider than the frame: reflect repeatedly
        coord = np.mod(start + np.arange(n), 2 * size)
        np.add.at(out, np.where(coord < size, coord, 2 * size - 1 - coord), full)
    return np.moveaxis(out, 0, axis)


def _linear_convolution(region: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """The full linear convolution (float32) of ``region`` with ``kernel``, by rfft2 at
    scipy.fft.next_fast_len sizes on all cores."""
    from scipy import fft

    shape = (region.shape[0] + kernel.shape[0] - 1, region.shape[1] + kernel.shape[1] - 1)
    fast = (fft.next_fast_len(shape[0], real=True), fft.next_fast_len(shape[1], real=True))
    spec = fft.rfft2(region, fast, workers=-1)
    spec *= fft.rfft2(kernel, fast, workers=-1)
    return fft.irfft2(spec, fast, workers=-1)[:shape[0], :shape[1]]


def convolve_tiled(image, kernels) -> np.ndarray:
    """``image`` (H, W) or (H, W, C) convolved with the tiled PSF ``kernels[j][i]`` (tile row
    j of ny, column i of nx; each a (kh, kw) array, or for a C-channel image a list of C arrays),
    module docstring. Returns float32 of the image's shape."""
    img = np.asarray(image, np.float32)
    squeeze = img.ndim == 2
    if squeeze:
        img = img[..., None]
    h, w, nc = img.shape
    ny, nx = len(kernels), len(kernels[0])
    wy, wx = tent_weights(h, ny), tent_weights(w, nx)
    out = np.zeros((h, w, nc), np.float32)
    for j in range(ny):
        rows = np.flatnonzero(wy[j] > 0)
        r0, r1 = rows[0], rows[-1] + 1
        for i in range(nx):
            cols = np.flatnonzero(wx[i] > 0)
            c0, c1 = cols[0], cols[-1] + 1
            weight = (wy[j, r0:r1, None] * wx[i, None, c0:c1]).astype(np.float32)
            for c in range(nc):
                k = np.asarray(kernels[j][i] if squeeze else kernels[j][i][c], np.float32)
                ry, rx = k.shape[0] // 2, k.shape[1] // 2
                region = img[r0:r1, c0:c1, c] * weight
                part = region * k[0, 0] if k.size == 1 else _linear_convolution(region, k)
                # part[0, 0] lies at frame (r0 − ry, c0 − rx)
                lo_y, lo_x = r0 - ry, c0 - rx
                if lo_y >= 0 and lo_x >= 0 and lo_y + part.shape[0] <= h and lo_x + part.shape[1] <= w:
                    out[lo_y:lo_y + part.shape[0], lo_x:lo_x + part.shape[1], c] += part
                else:
                    out[..., c] += _fold_axis(_fold_axis(part, lo_y, h, 0), lo_x, w, 1)
    return out[..., 0] if squeeze else out
