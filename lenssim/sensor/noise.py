"""Charge collection (stage 3): shot noise, dark current, PRNU, DSNU, full well, blooming.

All charges are in electrons (e⁻), arrays shaped (H, W) or (H, W, K), float32.

Fixed patterns (PRNU, DSNU, row/column FPN in :mod:`lenssim.sensor.readout`) belong to one sensor
*instance*: they are drawn from ``numpy.random.default_rng([sensor_seed, H, W, tag])`` and so are the
same in every frame of that sensor (and of that image size), different for another ``seed``. Each is
normalised to zero mean and exactly the configured spatial standard deviation, so the EMVA 1288
spatial measurement recovers the configured value without the ±1/√(2N) scatter of one random draw.

Temporal noise (shot noise, read noise) is drawn in blocks of :data:`BLOCK_ROWS` rows, each from its
own Generator seeded by (render seed, frame index, stream, block), so blocks can run on several threads
(numpy releases the GIL while it fills arrays) and the result does not depend on the thread count.

References: EMVA Standard 1288 Release 4.0 Linear, §2.2–2.5 (linear signal model: μe = η·μp + μd,
σ²e = μe Poisson; PRNU as the relative spatial std of the photo-response, DSNU as the spatial std of
the dark signal in e⁻); J. R. Janesick, *Photon Transfer* (SPIE, 2007), ch. 3, 7 (dark current
doubling temperature, full well, blooming).
"""

from __future__ import annotations

import concurrent.futures
import os

import numpy as np

# tags that separate the fixed-pattern streams of one sensor instance
TAG_PRNU, TAG_DSNU, TAG_ROW, TAG_COL = 0x5052, 0x4453, 0x524F, 0x434F
_TEMPORAL_TAG = 0x7E3B


TAG_SHOT, TAG_READ = 0x5307, 0x5245
BLOCK_ROWS = 256
_PARALLEL_MIN_PIXELS = 1 << 20
_POOL: concurrent.futures.ThreadPoolExecutor | None = None


def temporal_rng(seed: int, frame_index: int, stream: int = 0, block: int = 0) -> np.random.Generator:
    """The Generator of one block of one frame's temporal noise: depends on its arguments only."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFFFFFF, int(frame_index), _TEMPORAL_TAG, stream, block])


def _blocks(n_rows: int, fill, n_pixels: int) -> None:
    global _POOL
    starts = range(0, n_rows, BLOCK_ROWS)
    workers = min(os.cpu_count() or 1, 8)
    if n_pixels < _PARALLEL_MIN_PIXELS or workers == 1:
        for b, r0 in enumerate(starts):
            fill(b, slice(r0, r0 + BLOCK_ROWS))
        return
    if _POOL is None:
        _POOL = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="lenssim-noise")
    list(_POOL.map(lambda a: fill(a[0], slice(a[1], a[1] + BLOCK_ROWS)), enumerate(starts)))


def poisson_counts(mean_e: np.ndarray, seed: int, frame_index: int) -> np.ndarray:
    """Poisson-distributed counts with means ``mean_e`` (e⁻, negatives taken as 0), float32."""
    out = np.empty(mean_e.shape, np.float32)

    def fill(b, rows):
        m = np.maximum(mean_e[rows], 0)
        out[rows] = temporal_rng(seed, frame_index, TAG_SHOT, b).poisson(m)

    _blocks(mean_e.shape[0], fill, mean_e.size)
    return out


def gaussian(shape: tuple, sigma: float, seed: int, frame_index: int, stream: int = TAG_READ) -> np.ndarray:
    """Zero-mean Gaussian noise of rms ``sigma`` (float32, ``shape``)."""
    out = np.empty(shape, np.float32)
    s = np.float32(sigma)

    def fill(b, rows):
        v = out[rows]
        temporal_rng(seed, frame_index, stream, b).standard_normal(v.shape, dtype=np.float32, out=v)
        v *= s

    _blocks(shape[0], fill, int(np.prod(shape)))
    return out


def fixed_pattern(sensor_seed: int, shape: tuple[int, ...], tag: int, std: float) -> np.ndarray:
    """Zero-mean Gaussian pattern with spatial std exactly ``std`` (float32, ``shape``); zeros if std == 0."""
    if std == 0 or int(np.prod(shape)) < 2:
        return np.zeros(shape, dtype=np.float32)
    rng = np.random.default_rng([int(sensor_seed) & 0xFFFFFFFFFFFF, *[int(s) for s in shape], tag])
    p = rng.standard_normal(shape, dtype=np.float32)
    p -= p.mean(dtype=np.float64)
    p *= np.float32(std / p.std(dtype=np.float64))
    return p


def prnu_gain(sensor_seed: int, shape: tuple[int, int], prnu_frac: float) -> np.ndarray:
    """Per-pixel photo-response gain 1 + p, std(p) = ``prnu_frac`` (fraction, e.g. 0.01 for 1 %)."""
    g = fixed_pattern(sensor_seed, shape, TAG_PRNU, prnu_frac)
    g += np.float32(1.0)
    return g


def dsnu_offset(sensor_seed: int, shape: tuple[int, int], dsnu_e: float) -> np.ndarray:
    """Per-pixel dark-signal offset in e⁻ (zero mean, spatial std ``dsnu_e``)."""
    return fixed_pattern(sensor_seed, shape, TAG_DSNU, dsnu_e)


def dark_current_rate(dark_e_per_s: float, temperature_c: float, reference_c: float,
                      doubling_c: float | None) -> float:
    """Dark current at ``temperature_c``: I·2^((T − T_ref)/T_double) e⁻/s/pixel (Janesick 2007 §7.2).

    ``doubling_c`` None or 0 disables the temperature dependence (returns ``dark_e_per_s``).
    """
    if not doubling_c:
        return float(dark_e_per_s)
    return float(dark_e_per_s) * 2.0 ** ((temperature_c - reference_c) / doubling_c)


def shot_noise(mean_e: np.ndarray, seed: int, frame_index: int) -> np.ndarray:
    """Photon (and dark-current) shot noise: Poisson counts of the mean electrons, float32."""
    return poisson_counts(mean_e, seed, frame_index)


def full_well(e: np.ndarray, full_well_e: float, blooming: bool = False,
              max_spill_px: int = 16) -> tuple[np.ndarray, int]:
    """Clip charge at the full-well capacity; returns (electrons, number of pixels that overflowed).

    With ``blooming`` the excess of a full pixel spills half up, half down its column (axis 0), as
    in a CCD whose vertical barriers are the weakest: each half travels outward pixel by pixel and
    fills the first pixels with room. A bloom reaches at most ``max_spill_px`` pixels beyond the pixel
    it started from; what is left then is drained (as by an anti-blooming drain), and charge that
    reaches the top or bottom edge is lost. Without blooming all excess is drained at once.
    Only the columns that overflow are processed.
    """
    fw = np.float32(full_well_e)
    over = e > fw
    n_over = int(np.count_nonzero(over))
    if n_over == 0:
        return e, 0
    out = np.minimum(e, fw)
    if blooming:
        cols = np.flatnonzero(over.any(axis=tuple(i for i in range(e.ndim) if i != 1)))
        c0, c1 = int(cols[0]), int(cols[-1]) + 1
        sub = out[:, c0:c1]
        up = np.maximum(e[:, c0:c1] - fw, 0) * np.float32(0.5)
        down = up.copy()
        for _ in range(max_spill_px):
            up[:-1] = up[1:]
            up[-1] = 0
            down[1:] = down[:-1].copy()
            down[0] = 0
            for flux in (up, down):
                take = np.minimum(flux, fw - sub)
                sub += take
                flux -= take
            if not (up.any() or down.any()):
                break
        out[:, c0:c1] = sub
    return out, n_over
