"""Demosaicing (stage 5b, for the preview only): Bayer mosaic (H, W) → (H, W, 3) linear RGB.

- ``bilinear``: each missing colour is the mean of its nearest same-colour neighbours.
- ``malvar`` (default): Malvar, He & Cutler, "High-quality linear interpolation for demosaicing of
  Bayer-patterned color images", Proc. IEEE ICASSP 2004, vol. 3, pp. 485–488 — bilinear corrected
  by the Laplacian of the known channel (the 5×5 kernels of their Fig. 2, gains α = 1/2, β = 5/8, γ = 3/4).

Borders are mirrored without repeating the edge pixel (reflect-101), which keeps the Bayer phase.
Input and output are float32 in the same units (DN above black level, or e⁻). Uses OpenCV's
``filter2D`` when it is importable (fast), else a numpy shifted-sum convolution (same result).
"""

from __future__ import annotations

from typing import cast

import numpy as np

from lenssim.sensor.cfa import pattern_block

METHODS = ("bilinear", "malvar")

_K_G_BILIN = np.array([[0, 1, 0], [1, 4, 1], [0, 1, 0]], np.float32) / 4
_K_RB_BILIN = np.array([[1, 2, 1], [2, 4, 2], [1, 2, 1]], np.float32) / 4
# Malvar-He-Cutler 2004, Fig. 2 (all /8)
_K_G_AT_RB = (
    np.array([[0, 0, -1, 0, 0], [0, 0, 2, 0, 0], [-1, 2, 4, 2, -1], [0, 0, 2, 0, 0], [0, 0, -1, 0, 0]], np.float32) / 8
)
_K_ROW = (
    np.array(
        [[0, 0, 0.5, 0, 0], [0, -1, 0, -1, 0], [-1, 4, 5, 4, -1], [0, -1, 0, -1, 0], [0, 0, 0.5, 0, 0]], np.float32
    )
    / 8
)
_K_COL = _K_ROW.T.copy()
_K_DIAG = (
    np.array(
        [[0, 0, -1.5, 0, 0], [0, 2, 0, 2, 0], [-1.5, 0, 6, 0, -1.5], [0, 2, 0, 2, 0], [0, 0, -1.5, 0, 0]], np.float32
    )
    / 8
)


def convolve(img: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Same-size 2-D correlation with reflect-101 borders (kernels here are symmetric)."""
    img = np.ascontiguousarray(img, dtype=np.float32)
    try:
        import cv2

        return cv2.filter2D(img, cv2.CV_32F, kernel, borderType=cv2.BORDER_REFLECT_101)
    except ImportError:
        pass
    r = kernel.shape[0] // 2
    p = np.pad(img, r, mode="reflect")
    out = np.zeros_like(img)
    h, w = img.shape
    for (i, j), k in np.ndenumerate(kernel):
        if k != 0:
            out += np.float32(k) * p[i : i + h, j : j + w]
    return out


def _site_types(pattern: str):
    """For each of the 4 sites of the 2×2 block: (dy, dx, colour, row colour for G sites)."""
    b = pattern_block(pattern)
    out = []
    for dy in (0, 1):
        for dx in (0, 1):
            c = int(b[dy, dx])
            row_other = int(b[dy, 1 - dx])  # the non-G colour on this row when c is G
            out.append((dy, dx, c, row_other))
    return out


def bilinear_planes(raw: np.ndarray, pattern: str) -> list[np.ndarray]:
    """Bilinear demosaic of an (H, W) Bayer mosaic as three (H, W) float32 planes R, G, B."""
    raw = np.asarray(raw, dtype=np.float32)
    h, w = raw.shape
    b = pattern_block(pattern)
    planes = []
    for c in range(3):
        mask = np.zeros((h, w), np.float32)
        for dy in (0, 1):
            for dx in (0, 1):
                if b[dy, dx] == c:
                    mask[dy::2, dx::2] = 1
        planes.append(convolve(raw * mask, _K_G_BILIN if c == 1 else _K_RB_BILIN))
    return planes


def bilinear(raw: np.ndarray, pattern: str) -> np.ndarray:
    """Bilinear demosaic of an (H, W) Bayer mosaic → (H, W, 3) float32."""
    return np.stack(bilinear_planes(raw, pattern), axis=-1)


def malvar_sites(raw: np.ndarray, pattern: str) -> list[tuple[int, int, list[np.ndarray]]]:
    """Malvar-He-Cutler (2004) demosaic of an (H, W) Bayer mosaic, unassembled: for each site (dy, dx)
    of the 2×2 block, the three full-size (H, W) float32 images whose pixels at that site
    ``[dy::2, dx::2]`` are its R, G and B (the mosaic itself or one of four filtered images)."""
    raw = np.asarray(raw, dtype=np.float32)
    f_g = convolve(raw, _K_G_AT_RB)
    f_row = convolve(raw, _K_ROW)
    f_col = convolve(raw, _K_COL)
    f_diag = convolve(raw, _K_DIAG)
    out = []
    for dy, dx, c, row_other in _site_types(pattern):
        src: list[np.ndarray | None] = [None, None, None]
        if c == 1:  # green site: R and B from the row / column kernels
            src[1], src[row_other], src[2 - row_other] = raw, f_row, f_col
        else:
            src[c], src[1], src[2 - c] = raw, f_g, f_diag
        out.append((dy, dx, cast(list[np.ndarray], src)))  # all three filled above
    return out


def malvar(raw: np.ndarray, pattern: str) -> np.ndarray:
    """Malvar-He-Cutler (2004) demosaic of an (H, W) Bayer mosaic → (H, W, 3) float32."""
    raw = np.asarray(raw, dtype=np.float32)
    h, w = raw.shape
    out = np.empty((h, w, 3), np.float32)
    for dy, dx, src in malvar_sites(raw, pattern):
        s = (slice(dy, None, 2), slice(dx, None, 2))
        for c in range(3):
            out[s + (c,)] = src[c][s]
    return out


def demosaic(raw: np.ndarray, pattern: str, method: str = "malvar") -> np.ndarray:
    if method == "bilinear":
        return bilinear(raw, pattern)
    if method == "malvar":
        return malvar(raw, pattern)
    raise ValueError(f"unknown demosaic method {method!r}; one of {', '.join(METHODS)}")
