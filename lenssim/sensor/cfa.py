"""Colour filter array (stage 5a): Bayer patterns and mosaicking.

A pattern is named by its top-left 2×2 block read row by row, e.g. ``RGGB`` = R at (row 0, col 0),
G at (0, 1) and (1, 0), B at (1, 1) — the convention of dcraw / LibRaw and of DNG's CFAPattern.
Colour indices are R = 0, G = 1, B = 2. ``none`` means a monochrome sensor (one colour, index 0).
"""

from __future__ import annotations

import numpy as np

PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")
_INDEX = {"R": 0, "G": 1, "B": 2}


def pattern_block(pattern: str) -> np.ndarray:
    """2×2 int array of colour indices for ``pattern`` (one of :data:`PATTERNS`)."""
    p = pattern.upper()
    if p not in PATTERNS:
        raise ValueError(f"unknown Bayer pattern {pattern!r}; one of {', '.join(PATTERNS)}")
    return np.array([[_INDEX[p[0]], _INDEX[p[1]]], [_INDEX[p[2]], _INDEX[p[3]]]], dtype=np.int8)


def colour_index(pattern: str, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int8 map of the colour index at each pixel."""
    h, w = shape
    b = pattern_block(pattern)
    return np.tile(b, ((h + 1) // 2, (w + 1) // 2))[:h, :w]


def mosaic(image: np.ndarray, pattern: str) -> np.ndarray:
    """Sample an (H, W, 3) image through the CFA: (H, W), each pixel keeps its own colour."""
    h, w, _ = image.shape
    out = np.empty((h, w), dtype=image.dtype)
    b = pattern_block(pattern)
    for dy in (0, 1):
        for dx in (0, 1):
            out[dy::2, dx::2] = image[dy::2, dx::2, b[dy, dx]]
    return out


def per_site(values_kc: np.ndarray, pattern: str, shape: tuple[int, int]) -> np.ndarray:
    """Expand per-colour rows ``values_kc`` (3, C) to per-pixel (H, W, C) through the CFA."""
    idx = colour_index(pattern, shape)
    return np.asarray(values_kc)[idx]
