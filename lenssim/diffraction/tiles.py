"""A spatially varying PSF as tiles: one kernel per tile centre, blended by a partition of unity.

The frame (H, W) is cut into ``nx × ny`` equal tiles; tile (i, j) has its kernel k_ij, the PSF
of the field point at its centre (c_x,i, c_y,j) = ((i + ½)·W/nx − ½, (j + ½)·H/ny − ½) in
pixel coordinates. Each source pixel's light is shared among the tiles by bilinear weights
w_ij(x, y) = t_i(x)·s_j(y), the tents between neighbouring centres (clamped to 1 beyond the
outer centres), which sum to 1 everywhere (a partition of unity), and each share is spread by
that tile's kernel:

    out = Σ_ij k_ij ⊛ (w_ij · image)

— the PSF belongs to the *source* point, so each source pixel's flux is spread whole (each kernel
sums to 1, the weights to 1; what lands beyond the frame is lost), and the result is continuous
across tile boundaries (the weights are):
no seams, the PSF varying linearly between centres (Nagy & O'Leary, "Restoring images degraded by
spatially variant blur", SIAM J. Sci. Comput. 19 (1998) 1063, the piecewise-constant PSF
interpolated). Each term is a linear FFT convolution of the weight's support (the tiles around
the centre) grown by the kernel's radius.

Edges: none are mirrored. The image given may be the frame with a ``margin`` = (m_x, m_y) of
rendered pixels on each side (:mod:`lenssim.diffraction.margin`; the stage renders m = the
largest kernel radius): the margin's pixels belong to the outer tiles (the weights are 1 beyond
the outer centres), their light is spread into the frame, and the result is the frame alone —
the light the kernels carry out of it is lost, as on a sensor.

Cost (:func:`convolve_tiled` with a :func:`plan`): per tile one float32 real FFT of the weighted
support of all channels at once, padded by the kernel to scipy.fft.next_fast_len sizes, times
the kernels' spectra (computed once in the plan, kept by the stage with its PSFs), one inverse;
the parts inside the frame are added into it.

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


def tent_weights(size: int, count: int, margin: int = 0) -> np.ndarray:
    """(count, size + 2·margin) weights of each tile along one axis of a frame of ``size`` pixels
    rendered with ``margin`` more on each side (column k: frame pixel k − margin): linear between
    neighbouring centres, 1 beyond the outer ones; each column sums to 1."""
    x = np.arange(-int(margin), size + int(margin), dtype=np.float64)
    n = x.size
    if count == 1:
        return np.ones((1, n))
    c = tile_centres(size, count)
    pos = np.clip(np.interp(x, c, np.arange(count)), 0, count - 1)
    w = np.zeros((count, n))
    lo = np.minimum(np.floor(pos).astype(int), count - 2)
    frac = pos - lo
    w[lo, np.arange(n)] = 1.0 - frac
    w[lo + 1, np.arange(n)] += frac
    return w


def _padded(kernels, ry: int, rx: int) -> np.ndarray:
    """(C, 2ry+1, 2rx+1) float32: each centred kernel zero-padded to the common half-sizes."""
    out = np.zeros((len(kernels), 2 * ry + 1, 2 * rx + 1), np.float32)
    for c, k in enumerate(kernels):
        hy, hx = k.shape[0] // 2, k.shape[1] // 2
        out[c, ry - hy : ry + hy + 1, rx - hx : rx + hx + 1] = k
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
    """What :func:`convolve_tiled` needs besides the image, made once per (frame size, margin,
    channels, kernels) by :func:`plan`: the frame's ``height`` × ``width``, the rendered
    ``margin`` (m_x, m_y) px per side, the terms of the tiles (supports in the rendered image's
    pixels) and ``reach``, the largest kernel half-size."""

    height: int
    width: int
    channels: int
    margin: tuple
    reach: int
    terms: tuple


def plan(height: int, width: int, kernels, channels: int | None = None, margin=(0, 0)) -> TiledPlan:
    """The :class:`TiledPlan` of ``kernels`` (as :func:`convolve_tiled`; ``channels`` None: one
    kernel per tile for a 2-D image) on a ``height`` × ``width`` frame rendered with ``margin`` =
    (m_x, m_y) px more on each side: per tile the weight's support, the FFT size
    (scipy.fft.next_fast_len of support + kernel − 1 per axis) and the kernels' spectra there,
    computed once (the stage keeps the plan with its PSFs)."""
    from scipy import fft

    mx, my = (int(m) for m in margin)
    ny, nx = len(kernels), len(kernels[0])
    wy, wx = tent_weights(height, ny, my), tent_weights(width, nx, mx)
    terms, reach = [], 0
    for j in range(ny):
        rows = np.flatnonzero(wy[j] > 0)
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        for i in range(nx):
            cols = np.flatnonzero(wx[i] > 0)
            c0, c1 = int(cols[0]), int(cols[-1]) + 1
            ks = (
                [np.asarray(kernels[j][i], np.float64)]
                if channels is None
                else [np.asarray(k, np.float64) for k in kernels[j][i]]
            )
            weight = (wy[j, r0:r1, None] * wx[i, None, c0:c1]).astype(np.float32)
            ry, rx = max(k.shape[0] // 2 for k in ks), max(k.shape[1] // 2 for k in ks)
            reach = max(reach, ry, rx)
            if ry == 0 and rx == 0:
                scales = np.array([k[0, 0] for k in ks], np.float32)[:, None, None]
                terms.append(_Term(r0, r1, c0, c1, weight, 0, 0, (), None, scales))
                continue
            fast = (fft.next_fast_len(r1 - r0 + 2 * ry, real=True), fft.next_fast_len(c1 - c0 + 2 * rx, real=True))
            # rfft2 pruned: along x only the kernel's 2ry+1 rows are non-zero, then along y
            rows_x = fft.rfft(_padded(ks, ry, rx), fast[1], axis=-1, workers=workers())
            spectra = fft.fft(rows_x, fast[0], axis=-2, workers=workers()).astype(np.complex64)
            terms.append(_Term(r0, r1, c0, c1, weight, ry, rx, fast, spectra, None))
    return TiledPlan(int(height), int(width), 1 if channels is None else int(channels), (mx, my), reach, tuple(terms))


def convolve_tiled(image, kernels, tiled_plan: TiledPlan | None = None, margin=(0, 0)) -> np.ndarray:
    """``image`` (H + 2m_y, W + 2m_x) or (…, C): a frame rendered with ``margin`` = (m_x, m_y)
    px on each side, convolved with the tiled PSF ``kernels[j][i]`` (tile row j of ny, column i of
    nx over the frame; each a (kh, kw) array, or for a C-channel image a list of C arrays), module
    docstring; the frame (H, W) is returned, float32. ``tiled_plan``: :func:`plan` of these
    kernels for this frame and margin (made here when None). Per tile one real FFT of the weighted
    support (all channels at once, float32) grown by the kernel, times the kernels' cached
    spectra, one inverse, added into the frame where it lands inside it."""
    from scipy import fft

    img = np.asarray(image, np.float32)
    squeeze = img.ndim == 2
    planes = np.ascontiguousarray(img[None] if squeeze else np.moveaxis(img, -1, 0))  # (C, H', W')
    nc, hr, wr = planes.shape
    mx, my = (int(m) for m in (tiled_plan.margin if tiled_plan is not None else margin))
    h, w = hr - 2 * my, wr - 2 * mx
    if h < 1 or w < 1:
        raise ValueError(f"convolve_tiled: a margin of {mx}x{my} px leaves no frame in a {wr}x{hr} image")
    p = tiled_plan or plan(h, w, kernels, None if squeeze else nc, (mx, my))
    if (p.height, p.width, p.channels) != (h, w, nc):
        raise ValueError("convolve_tiled: the plan was made for another image size or channel count")
    out = np.zeros((nc, h, w), np.float32)
    threads = workers()
    for t in p.terms:
        region = planes[:, t.r0 : t.r1, t.c0 : t.c1] * t.weight
        if t.spectra is None:
            part = region * t.scales
        else:
            spec = fft.rfft2(region, t.fast, workers=threads)
            spec *= t.spectra
            part = fft.irfft2(spec, t.fast, workers=threads)[:, : t.r1 - t.r0 + 2 * t.ry, : t.c1 - t.c0 + 2 * t.rx]
        # part[:, 0, 0] lies at rendered (r0 − ry, c0 − rx), frame (r0 − ry − m_y, c0 − rx − m_x)
        _add_inside(out, part, t.r0 - t.ry - my, t.c0 - t.rx - mx)
    out = out[0] if squeeze else np.moveaxis(out, 0, -1)
    return np.ascontiguousarray(out)


def _add_inside(frame: np.ndarray, part: np.ndarray, y0: int, x0: int) -> None:
    """Add ``part`` (C, ph, pw), whose [:, 0, 0] lies at frame pixel (y0, x0), to ``frame``
    (C, H, W) where it overlaps; the rest leaves the frame."""
    _, h, w = frame.shape
    ya, xa = max(0, y0), max(0, x0)
    yb, xb = min(h, y0 + part.shape[1]), min(w, x0 + part.shape[2])
    if ya < yb and xa < xb:
        frame[:, ya:yb, xa:xb] += part[:, ya - y0 : yb - y0, xa - x0 : xb - x0]
