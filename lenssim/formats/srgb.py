"""sRGB encoding (IEC 61966-2-1) of linear images: the exact transfer function and the 8-bit
preview codes through one 16-bit table, used by the frame preview and the sensor's preview."""

from __future__ import annotations

import functools

import numpy as np


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function; input linear in [0, 1], output in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


#: entries of the 8-bit code table: linear values k / 65535
_SRGB_LUT_SIZE = 1 << 16


@functools.lru_cache(maxsize=1)
def _srgb_lut() -> np.ndarray:
    """uint8 sRGB codes for linear values k/65535: within 0.05 of a code of the exact encoding."""
    x = np.arange(_SRGB_LUT_SIZE, dtype=np.float64) / (_SRGB_LUT_SIZE - 1)
    return np.round(srgb_encode(x) * 255.0).astype(np.uint8)


def srgb_8bit(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """uint8 sRGB codes of linear values (any shape, the same shape out) times ``exposure``:
    clipped to [0, 1], NaN and −inf → 0, +inf → 255, through the 16-bit table."""
    top = np.float32(_SRGB_LUT_SIZE - 1)
    idx = np.multiply(np.asarray(linear, dtype=np.float32), np.float32(top * exposure))
    np.fmax(idx, np.float32(0.0), out=idx)  # fmax drops NaN: NaN → 0, and -inf → 0
    np.fmin(idx, top, out=idx)  # +inf → the top code
    idx += np.float32(0.5)
    return _srgb_lut()[idx.astype(np.uint16)]


def preview_8bit(image: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, C) linear radiance → (H, W, 3 or 1) uint8 sRGB, values above 1 clipped, NaN → 0."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[2] > 3:
        img = img[..., :3]
    return srgb_8bit(img, exposure)
