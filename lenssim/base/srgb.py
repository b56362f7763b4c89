"""sRGB encoding (IEC 61966-2-1) of linear images: the exact transfer function and the 8-bit
preview codes through one 16-bit table, used by the frame preview and the sensor's preview."""

from __future__ import annotations

import functools

import numpy as np


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function; input linear in [0, 1], output in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """The inverse of :func:`srgb_encode`: sRGB values in [0, 1] (clipped) → linear in [0, 1]."""
    c = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


#: entries of the 8-bit code table: linear values k / 65535
_SRGB_LUT_SIZE = 1 << 16


@functools.lru_cache(maxsize=1)
def srgb_lut() -> np.ndarray:
    """uint8 sRGB codes for linear values k/65535: within 0.05 of a code of the exact encoding."""
    x = np.arange(_SRGB_LUT_SIZE, dtype=np.float64) / (_SRGB_LUT_SIZE - 1)
    return np.round(srgb_encode(x) * 255.0).astype(np.uint8)


#: values encoded per block by :func:`srgb_8bit`: its float32 and uint16 scratch (384 kB) is
#: allocated once per call and stays in the cache, instead of 6 bytes per value of the whole frame
#: (226 MB at 4096×3072 RGB); 2.9× faster at 640×480 than 1M-value blocks, 1.8× at 1080p
_SRGB_BLOCK = 1 << 16


def srgb_8bit(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """uint8 sRGB codes of linear values (any shape, the same shape out) times ``exposure``:
    clipped to [0, 1], NaN and −inf → 0, +inf → 255, through the 16-bit table (in blocks of
    :data:`_SRGB_BLOCK` values: the same codes, without frame-sized temporaries)."""
    src = np.asarray(linear)
    flat = src.reshape(-1)  # a view when contiguous; the blocks below convert to float32 as they go
    out = np.empty(flat.shape, np.uint8)
    n = min(flat.size, _SRGB_BLOCK)
    scratch, codes = np.empty(n, np.float32), np.empty(n, np.uint16)
    for start in range(0, flat.size, _SRGB_BLOCK):
        part = flat[start : start + _SRGB_BLOCK]
        buf = scratch[: part.size]
        np.copyto(buf, part, casting="unsafe")  # to float32 first: the product is rounded in float32
        srgb_8bit_into(buf, out[start : start + part.size], exposure, codes[: part.size])
    return out.reshape(src.shape)


def srgb_8bit_into(
    linear: np.ndarray, out: np.ndarray, exposure: float = 1.0, codes: np.ndarray | None = None
) -> np.ndarray:
    """:func:`srgb_8bit` of a float32 ``linear`` (overwritten: used as scratch) written into the uint8
    array ``out`` of its shape (a view is fine): the same codes, without temporaries. ``codes``: a
    uint16 scratch array of that shape for the table indices (else one is made)."""
    top = np.float32(_SRGB_LUT_SIZE - 1)
    idx = np.multiply(linear, np.float32(top * exposure), out=linear)
    np.fmax(idx, np.float32(0.0), out=idx)  # fmax drops NaN: NaN → 0, and -inf → 0
    np.fmin(idx, top, out=idx)  # +inf → the top code
    idx += np.float32(0.5)
    if codes is None:
        codes = np.empty(idx.shape, np.uint16)
    np.copyto(codes, idx, casting="unsafe")  # truncation of x + 0.5 ≥ 0.5: rounding
    return np.take(srgb_lut(), codes, out=out, mode="clip")


def preview_8bit(image: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, C) linear radiance → (H, W, 3 or 1) uint8 sRGB, values above 1 clipped, NaN → 0."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[2] > 3:
        img = img[..., :3]
    return srgb_8bit(img, exposure)
