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

Cost (:func:`convolve_tiled` with a :func:`plan`): per tile one float32 real FFT of the weighted
support of all channels at once, padded by the kernel to scipy.fft.next_fast_len sizes, times
the kernels' spectra (computed once in the plan, kept by the stage with its PSFs), one inverse;
the parts are added into a canvas with the largest kernel radius as margin, folded once.

Arrays: (H, W) or (H, W, C), axis 0 = y (rows); kernels odd-sided, centred.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lenssim.diffraction.convolve import workers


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


def _padded(kernels, ry: int, rx: int) -> np.ndarray:
    """(C, 2ry+1, 2rx+1) float32: each centred kernel zero-padded to the common half-sizes."""
    out = np.zeros((len(kernels), 2 * ry + 1, 2 * rx + 1), np.float32)
    for c, k in enumerate(kernels):
        hy, hx = k.shape[0] // 2, k.shape[1] // 2
        out[c, ry - hy:ry + hy + 1, rx - hx:rx + hx + 1] = k
    return out


@dataclasses.dataclass(frozen=True)
class _Term:
    """One tile's share: its weight's support rows [r0, r1) × columns [c0, c1), the weight there
    (float32), the kernels' common half-sizes (ry, rx), the FFT size, and the kernels' real
    spectra (C, fy, fx//2+1) complex64 at that size, or per-channel scales for 1 × 1 kernels."""

    r0: int
    r1: int
    c0: int
    c1: int
    weight: np.ndarray
    ry: int
    rx: int
    fast: tuple
    spectra: np.ndarray | None
    scales: np.ndarray | None


@dataclasses.dataclass(frozen=True)
class TiledPlan:
    """What :func:`convolve_tiled` needs besides the image, made once per (image size, channels,
    kernels) by :func:`plan`: the terms of the tiles and the outer margin R (the largest kernel
    half-size) of the canvas the parts are added into before the edges fold."""

    height: int
    width: int
    channels: int
    margin: int
    terms: tuple


def plan(height: int, width: int, kernels, channels: int | None = None) -> TiledPlan:
    """The :class:`TiledPlan` of ``kernels`` (as :func:`convolve_tiled`; ``channels`` None: one
    kernel per tile for a 2-D image) on a ``height`` × ``width`` image: per tile the weight's
    support, the FFT size (scipy.fft.next_fast_len of support + kernel − 1 per axis) and the
    kernels' spectra there, computed once (the stage keeps the plan with its PSFs)."""
    from scipy import fft

    ny, nx = len(kernels), len(kernels[0])
    wy, wx = tent_weights(height, ny), tent_weights(width, nx)
    terms, margin = [], 0
    for j in range(ny):
        rows = np.flatnonzero(wy[j] > 0)
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        for i in range(nx):
            cols = np.flatnonzero(wx[i] > 0)
            c0, c1 = int(cols[0]), int(cols[-1]) + 1
            ks = [np.asarray(kernels[j][i], np.float64)] if channels is None else \
                [np.asarray(k, np.float64) for k in kernels[j][i]]
            weight = (wy[j, r0:r1, None] * wx[i, None, c0:c1]).astype(np.float32)
            ry, rx = max(k.shape[0] // 2 for k in ks), max(k.shape[1] // 2 for k in ks)
            margin = max(margin, ry, rx)
            if ry == 0 and rx == 0:
                scales = np.array([k[0, 0] for k in ks], np.float32)[:, None, None]
                terms.append(_Term(r0, r1, c0, c1, weight, 0, 0, (), None, scales))
                continue
            fast = (fft.next_fast_len(r1 - r0 + 2 * ry, real=True), fft.next_fast_len(c1 - c0 + 2 * rx, real=True))
            # rfft2 pruned: along x only the kernel's 2ry+1 rows are non-zero, then along y
            rows_x = fft.rfft(_padded(ks, ry, rx), fast[1], axis=-1, workers=workers())
            spectra = fft.fft(rows_x, fast[0], axis=-2, workers=workers()).astype(np.complex64)
            terms.append(_Term(r0, r1, c0, c1, weight, ry, rx, fast, spectra, None))
    return TiledPlan(int(height), int(width), 1 if channels is None else int(channels), margin, tuple(terms))


def convolve_tiled(image, kernels, tiled_plan: TiledPlan | None = None) -> np.ndarray:
    """``image`` (H, W) or (H, W, C) convolved with the tiled PSF ``kernels[j][i]`` (tile row
    j of ny, column i of nx; each a (kh, kw) array, or for a C-channel image a list of C arrays),
    module docstring. ``tiled_plan``: :func:`plan` of these kernels for this image size (made here
    when None). Per tile one real FFT of the weighted support (all channels at once, float32) grown
    by the kernel, times the kernels' cached spectra, one inverse; the parts are added into a
    canvas with a margin of the largest kernel radius, whose border is folded back (mirror)
    once at the end. Returns float32 of the image's shape."""
    from scipy import fft

    img = np.asarray(image, np.float32)
    squeeze = img.ndim == 2
    planes = np.ascontiguousarray(img[None] if squeeze else np.moveaxis(img, -1, 0))  # (C, H, W)
    nc, h, w = planes.shape
    p = tiled_plan or plan(h, w, kernels, None if squeeze else nc)
    if (p.height, p.width, p.channels) != (h, w, nc):
        raise ValueError("convolve_tiled: the plan was made for another image size or channel count")
    m = p.margin
    canvas = np.zeros((nc, h + 2 * m, w + 2 * m), np.float32)
    threads = workers()
    for t in p.terms:
        region = planes[:, t.r0:t.r1, t.c0:t.c1] * t.weight
        if t.spectra is None:
            part = region * t.scales
        else:
            spec = fft.rfft2(region, t.fast, workers=threads)
            spec *= t.spectra
            part = fft.irfft2(spec, t.fast, workers=threads)[:, :t.r1 - t.r0 + 2 * t.ry, :t.c1 - t.c0 + 2 * t.rx]
        # part[:, 0, 0] lies at frame (r0 − ry, c0 − rx), canvas (m + r0 − ry, m + c0 − rx)
        y0, x0 = m + t.r0 - t.ry, m + t.c0 - t.rx
        canvas[:, y0:y0 + part.shape[1], x0:x0 + part.shape[2]] += part
    out = _fold_canvas(canvas, m, h, w)
    out = out[0] if squeeze else np.moveaxis(out, 0, -1)
    return np.ascontiguousarray(out)


def _fold_canvas(canvas: np.ndarray, m: int, h: int, w: int) -> np.ndarray:
    """The (C, h, w) frame of a (C, h + 2m, w + 2m) ``canvas`` whose margin m is folded back into
    it, mirrored at the edge it crossed (half-sample: frame coordinate −1 → 0, h → h − 1), in place
    for a margin within the frame (:func:`_fold_axis` for a wider one)."""
    if m == 0:
        return canvas
    if m > h or m > w:
        return _fold_axis(_fold_axis(canvas, -m, h, 1), -m, w, 2)
    canvas[:, m:2 * m] += canvas[:, m - 1::-1]
    canvas[:, h:h + m] += canvas[:, h + 2 * m - 1:h + m - 1:-1]
    rows = canvas[:, m:m + h]
    rows[:, :, m:2 * m] += rows[:, :, m - 1::-1]
    rows[:, :, w:w + m] += rows[:, :, w + 2 * m - 1:w + m - 1:-1]
    return rows[:, :, m:m + w]
