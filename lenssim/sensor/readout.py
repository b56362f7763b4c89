"""Readout (stage 4): read noise, offset non-uniformity, conversion gain, black level, row/column FPN,
ADC quantisation and saturation.

Signal chain (EMVA Standard 1288 Release 4.0 Linear, §2.3, eq. 4–6):
    y = K·(n_e + n_read + o_DSNU) + b + r_row + c_col      [DN, analog]
    DN = clip(round(y), 0, 2^bits − 1)
with n_e the collected electrons, n_read ~ N(0, σ_read²) (e⁻), o_DSNU the fixed offset pattern (e⁻),
K the conversion gain (DN/e⁻), b the black level (DN), r_row / c_col fixed row / column patterns (DN).
Quantisation to integers adds σq² = 1/12 DN² of noise (EMVA 1288 §2.4). Nothing is clipped before
the ADC: negative read-noise excursions are real until the offset (see DESIGN.md), which is also why
the electron clip happens only at the full well.
"""

from __future__ import annotations

import numpy as np

from lenssim.sensor.blocks import for_row_blocks
from lenssim.sensor.noise import TAG_COL, TAG_READ, TAG_ROW, fixed_pattern, gaussian


def read_noise(shape, sigma_e: float, seed: int, frame_index: int) -> np.ndarray:
    """Gaussian read noise in e⁻ (float32, ``shape``), rms ``sigma_e`` ≥ 0; depends on (seed, frame)."""
    return gaussian(tuple(shape), sigma_e, seed, frame_index, TAG_READ)


def row_column_pattern(sensor_seed: int, shape: tuple[int, int], row_dn: float, col_dn: float) -> np.ndarray | None:
    """Fixed row + column offset pattern in DN (float32 (H, W)); None when both are 0."""
    if not row_dn and not col_dn:
        return None
    h, w = shape[:2]
    rows = fixed_pattern(sensor_seed, (h, 1), TAG_ROW, row_dn)
    cols = fixed_pattern(sensor_seed, (1, w), TAG_COL, col_dn)
    return rows + cols


def to_dn(
    signal_e: np.ndarray,
    gain_dn_per_e: float,
    black_level_dn: float,
    pattern_dn: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Analog output y = K·signal + black level (+ row/column pattern), DN, float32.

    ``out``: a float32 array of the signal's shape to write y into (it may be ``signal_e``); by default
    a new one. Computed in row bands on the sensor's thread pool (the same bytes as one pass).
    """
    k, b = np.float32(gain_dn_per_e), np.float32(black_level_dn)
    if out is None:
        out = np.empty(signal_e.shape, np.result_type(signal_e, np.float32))
    pattern = None if pattern_dn is None else (pattern_dn if signal_e.ndim == 2 else pattern_dn[..., None])

    def band(_, rows):
        y = out[rows]
        np.multiply(signal_e[rows], k, out=y)
        y += b
        if pattern is not None:
            y += pattern[rows]

    for_row_blocks(signal_e.shape[0], band, signal_e.size)
    return out


def dn_max(bit_depth: int) -> int:
    """Largest ADC code, 2^bits − 1."""
    return (1 << int(bit_depth)) - 1


def quantise(y: np.ndarray, bit_depth: int, quantisation: bool = True) -> tuple[np.ndarray, int, int]:
    """ADC: round to the nearest code and clip to 0..2^bits−1.

    Returns (DN, pixels clipped at the top, pixels clipped at 0). DN is uint16 for bit depths ≤ 16,
    uint32 above; with ``quantisation`` False the clipped analog values are returned as float32.
    One pass in row bands on the sensor's thread pool (counts, rounding, clipping, the integer codes).
    """
    top = np.float32(dn_max(bit_depth))
    codes = np.empty(y.shape, (np.uint16 if bit_depth <= 16 else np.uint32) if quantisation else np.float32)

    def band(_, rows):
        v = y[rows]
        counts = int(np.count_nonzero(v > top)), int(np.count_nonzero(v < 0))
        q = np.rint(v) if quantisation else v.copy()
        np.clip(q, 0, top, out=q)
        codes[rows] = q
        return counts

    counts = for_row_blocks(y.shape[0], band, y.size)
    return codes, sum(c[0] for c in counts), sum(c[1] for c in counts)
