"""Charge collection (stage 3): shot noise, dark current, PRNU, DSNU, full well, blooming.

All charges are in electrons (e⁻), arrays shaped (H, W) or (H, W, K), float32.

Fixed patterns (PRNU, DSNU, row/column FPN in :mod:`lenssim.sensor.readout`) belong to one sensor
*instance*: they are drawn from ``numpy.random.default_rng([sensor_seed, H, W, tag])`` and so are the
same in every frame of that sensor (and of that image size), different for another ``seed``. Each is
normalised to zero mean and exactly the configured spatial standard deviation, so the EMVA 1288
spatial measurement recovers the configured value without the ±1/√(2N) scatter of one random draw.

Temporal noise (shot noise, read noise) uses a Generator seeded from (render seed, frame index): see
:func:`temporal_rng`.

References: EMVA Standard 1288 Release 4.0 Linear, §2.2–2.5 (linear signal model: μe = η·μp + μd,
σ²e = μe Poisson; PRNU as the relative spatial std of the photo-response, DSNU as the spatial std of
the dark signal in e⁻); J. R. Janesick, *Photon Transfer* (SPIE, 2007), ch. 3, 7 (dark current
doubling temperature, full well, blooming).
"""

from __future__ import annotations

import numpy as np

# tags that separate the fixed-pattern streams of one sensor instance
TAG_PRNU, TAG_DSNU, TAG_ROW, TAG_COL = 0x5052, 0x4453, 0x524F, 0x434F
_TEMPORAL_TAG = 0x7E3B


def temporal_rng(seed: int, frame_index: int) -> np.random.Generator:
    """The Generator for one frame's temporal noise: depends on (seed, frame_index) only."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFFFFFF, int(frame_index), _TEMPORAL_TAG])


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


def shot_noise(mean_e: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Poisson-distributed electron counts with the given means (e⁻ ≥ 0), float32."""
    m = np.maximum(mean_e, 0, dtype=np.float32) if mean_e.dtype == np.float32 else np.maximum(mean_e, 0)
    return rng.poisson(m).astype(np.float32)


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
