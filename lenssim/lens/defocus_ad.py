"""The thin lens's defocus as a differentiable function of its focus distance and f-number: a
held all-in-focus (pinhole) render averaged over the aperture.

lenssim's thin lens sees a point at depth z from each aperture point s at its pinhole image
shifted by s·r/a, r = a·fx·(1/z − 1/z_f) (:func:`lenssim.camera.thinlens.blur_radius_px`). So the
thin-lens image at a pixel is the mean over the aperture disk of the pinhole image at the pixel
shifted by r·o, o over the unit disk, r taken at the depth the pixel sees: exact for a
fronto-parallel surface (one depth under the blur), and for any view-independent radiance; at
a depth edge the near surface's blur does not spread over the far one (the gather's known
limit). The disk is sampled at :data:`APERTURE_POINTS` fixed points (Vogel's spiral: uniform over
the disk, deterministic), each a bilinear tap of the held image, so the image and its gradient
are smooth in z_f, the aperture radius and fx. Units: m (z, z_f, a), px.
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.camera.thinlens import blur_radius_px
from lenssim.lens.warp import _sample_box_bilinear

#: Points on the unit disk the aperture is sampled at.
APERTURE_POINTS = 128
#: Aperture points summed per kernel (a kernel of 128 unrolled taps takes LLVM 13 s to compile).
CHUNK = 16


def aperture_points(n: int = APERTURE_POINTS) -> np.ndarray:
    """(n, 2) points on the unit disk, uniform in area: Vogel's spiral, r_k = √((k + ½)/n),
    θ_k = k·π(3 − √5) (H. Vogel, *Math. Biosci.* 44 (1979) 179)."""
    k = np.arange(n, dtype=np.float64)
    r = np.sqrt((k + 0.5) / n)
    theta = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(theta), r * np.sin(theta)], -1)


def defocus_ad(
    flat, size, channels: int, depth: np.ndarray, aperture_radius, focus_distance, fx_px, xp, n: int = APERTURE_POINTS
):
    """The thin-lens image of a held pinhole image, interleaved like ``flat`` (W·H·C values, row
    major, channel minor, AD Float): each value the mean of the pinhole image at its pixel shifted
    by r·o over :func:`aperture_points`, r = :func:`lenssim.camera.thinlens.blur_radius_px` of the
    pixel's ``depth`` (W·H, m along the optical axis; NaN or ≤ 0: nothing there, no blur) with
    ``aperture_radius`` (m), ``focus_distance`` (m) and ``fx_px`` (floats or AD Float64)."""
    dr, mod = xp.dr, xp.mod
    W, H = size
    C = channels
    pixel = dr.arange(mod.UInt32, W * H)  # one lane per pixel: its shifts computed once for all C channels
    u, v = mod.Float(pixel % W), mod.Float(pixel // W)
    z = mod.Float64(np.ascontiguousarray(depth, np.float64))
    seen = dr.isfinite(z) & (z > 0)
    r = dr.select(seen, blur_radius_px(dr.select(seen, z, 1.0), aperture_radius, focus_distance, fx_px), 0.0)
    r = mod.Float(r)
    accs = [mod.Float(0.0) for _ in range(C)]
    points = aperture_points(n)
    for start in range(0, n, CHUNK):  # one kernel per chunk, the same kernel each time: offsets are opaque
        for ox, oy in points[start : start + CHUNK]:
            dx, dy = dr.opaque(mod.Float, float(ox)), dr.opaque(mod.Float, float(oy))
            taps = _sample_box_bilinear(flat, H, W, C, list(range(C)), u + dx * r, v + dy * r, 1, xp)
            accs = [acc + tap for acc, tap in zip(accs, taps, strict=True)]
        dr.eval(*accs)
    out = dr.zeros(mod.Float, W * H * C)
    for c, acc in enumerate(accs):  # interleaved again (row major, channel minor)
        dr.scatter(out, acc * (1.0 / n), pixel * C + c)
    return out
