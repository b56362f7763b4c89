"""Sub-pixel checkerboard corners as saddle points of the Gaussian-smoothed image.

A checkerboard corner is an X-junction: two straight edges crossing, dark and bright wedges
alternating. Its image is point-symmetric about the junction (a wedge maps onto the opposite
wedge, of the same colour), and so is the image smoothed by any point-symmetric blur, so the
smoothed image's gradient vanishes exactly at the junction, where it has a saddle (Chen & Zhang,
"Image-based camera calibration using saddle points", 2005; the idea of ROCHADE, Placht et al.
2014). The whole inner board is point-symmetric about each inner corner in an affine view, so the
neighbouring squares do not move the saddle either; only perspective across the window and the
lens distortion's curvature do, and the wider the window the more noise averages out.

:func:`refine_saddles` finds the saddle of F(p) = Σ_q I(q) G_σ(p − q) — the pixel samples I(q)
(pixel centres at whole coordinates, OpenCV's convention) summed with a continuous Gaussian —
by Newton's method on ∇F = 0 with F's analytic gradient and Hessian at the sub-pixel point
itself, so no image is resampled or interpolated. The image should be linear in the light (the
linear EXR): a tone curve (sRGB) bends the partly covered edge pixels unevenly and the 8-bit
PNG adds quantisation (benchmarks/bench_calib_samplers.py measures both).

Units: pixels throughout; σ in pixels (the default: a fixed fraction of the local corner spacing,
clipped to [SIGMA_MIN_PX, SIGMA_MAX_PX]).
"""

from __future__ import annotations

import numpy as np

#: σ as a fraction of the distance to the nearest other corner (px/px): the Gaussian reaches
#: ±4σ ≈ 0.6 of a square, inside the 3×3 squares about the corner that are symmetric about it.
SIGMA_FRACTION = 0.15
#: σ's bounds (px): under 1 px the sampled sum is no longer a smooth function of p; above 5 px
#: the smoothing gained little on 1280×960 renders (bench_calib_samplers.py) while perspective grows.
SIGMA_MIN_PX, SIGMA_MAX_PX = 1.0, 5.0
#: The window's half-width beyond the largest shift, in σ: its Gaussian tails (e^(-w²/2)) cut unevenly
#: about a sub-pixel corner move it by ~1e-3 px at 4σ, < 1e-5 px at 5σ (an exact synthetic board).
WINDOW_SIGMAS = 5.0
#: Newton iterations at most, and the step (px) under which a corner has converged.
MAX_ITERATIONS, TOLERANCE_PX = 20, 1e-5
#: A corner that moves farther than this from its start (px) or whose Hessian is not a saddle
#: (det ≥ 0) keeps its start position: the window did not hold one X-junction.
MAX_SHIFT_PX = 2.0


def corner_sigmas(points) -> np.ndarray:
    """Per corner: σ (px) = SIGMA_FRACTION × the distance to its nearest other corner, clipped."""
    p = np.asarray(points, np.float64)
    if len(p) < 2:
        return np.full(len(p), SIGMA_MAX_PX)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return np.clip(SIGMA_FRACTION * d.min(axis=1), SIGMA_MIN_PX, SIGMA_MAX_PX)


def refine_saddles(image, points, sigma_px=None) -> tuple[np.ndarray, np.ndarray]:
    """(refined (M, 2) float64 [u, v] px, converged (M,) bool) for the corners ``points``
    (an initial estimate within about a pixel, e.g. ``findChessboardCornersSB``'s) in the 2D
    ``image`` (any real dtype; linear intensity is best). ``sigma_px``: a number, an (M,) array,
    or None for :func:`corner_sigmas`. A corner that does not converge keeps its start."""
    img = np.asarray(image, np.float64)
    if img.ndim != 2:
        raise ValueError(f"image: must be 2-D (got shape {img.shape})")
    start = np.asarray(points, np.float64).reshape(-1, 2)
    m = len(start)
    sig = corner_sigmas(start) if sigma_px is None else np.broadcast_to(np.asarray(sigma_px, np.float64), (m,))
    out, ok = start.copy(), np.zeros(m, bool)
    H, W = img.shape
    for s in np.unique(sig):  # one window size per σ
        sel = np.where(sig == s)[0]
        half = int(np.ceil(WINDOW_SIGMAS * s + MAX_SHIFT_PX)) + 1
        off = np.arange(-half, half + 1, dtype=np.float64)
        centre = np.rint(start[sel]).astype(int)
        inside = (
            (centre[:, 0] - half >= 0)
            & (centre[:, 0] + half < W)
            & (centre[:, 1] - half >= 0)
            & (centre[:, 1] + half < H)
        )
        sel, centre = sel[inside], centre[inside]
        if not len(sel):
            continue
        rows = centre[:, 1, None, None] + off.astype(int)[None, :, None]
        cols = centre[:, 0, None, None] + off.astype(int)[None, None, :]
        patch = img[rows, cols]  # (n, 2h+1, 2h+1): rows y, columns x
        p = start[sel] - centre  # sub-pixel position relative to each window's centre pixel
        done = np.zeros(len(sel), bool)
        good = np.ones(len(sel), bool)
        for _ in range(MAX_ITERATIONS):
            dx = p[:, 0, None] - off[None, :]  # (n, 2h+1): p − q along x
            dy = p[:, 1, None] - off[None, :]
            gx, gy = np.exp(-0.5 * (dx / s) ** 2), np.exp(-0.5 * (dy / s) ** 2)
            gx1, gy1 = -dx / s**2 * gx, -dy / s**2 * gy  # d/dp of G
            gx2, gy2 = (dx**2 / s**4 - 1 / s**2) * gx, (dy**2 / s**4 - 1 / s**2) * gy
            fx = np.einsum("nyx,ny,nx->n", patch, gy, gx1)
            fy = np.einsum("nyx,ny,nx->n", patch, gy1, gx)
            fxx = np.einsum("nyx,ny,nx->n", patch, gy, gx2)
            fyy = np.einsum("nyx,ny,nx->n", patch, gy2, gx)
            fxy = np.einsum("nyx,ny,nx->n", patch, gy1, gx1)
            det = fxx * fyy - fxy**2
            good &= det < 0
            det = np.where(det < 0, det, -1.0)
            step = -np.stack([(fyy * fx - fxy * fy) / det, (fxx * fy - fxy * fx) / det], axis=1)
            step = np.clip(step, -0.5, 0.5) * (good & ~done)[:, None]
            p = p + step
            good &= np.abs(p + centre - start[sel]).max(axis=1) <= MAX_SHIFT_PX
            done |= np.abs(step).max(axis=1) < TOLERANCE_PX
            if (done | ~good).all():
                break
        conv = good & done
        out[sel[conv]] = p[conv] + centre[conv]
        ok[sel[conv]] = True
    return out, ok
