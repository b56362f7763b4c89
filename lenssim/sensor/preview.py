"""The preview (the last sensor stage): raw DN → demosaiced, white-balanced, colour-corrected sRGB.

Raw DN → electrons (minus black level, / K) → demosaic (:mod:`lenssim.sensor.demosaic`) → inverse of
the sensor's response matrix (camera colours → rendered linear RGB, which also white-balances) →
scaled so that a neutral white just saturating the most sensitive colour is 1.0 → sRGB (IEC 61966-2-1).
"""

from __future__ import annotations

import numpy as np

from lenssim.errors import UserError
from lenssim.formats.srgb import srgb_8bit
from lenssim.sensor import demosaic as demosaic_mod
from lenssim.sensor.config import SensorConfig
from lenssim.sensor.response import response_for


def make_preview(dn: np.ndarray, cfg: SensorConfig, optics, n_channels: int = 3) -> np.ndarray:
    """Demosaiced, white-balanced, colour-corrected sRGB preview (H, W, 3) uint8.

    Raw DN → electrons (minus black level, / K) → demosaic → inverse of the sensor's response matrix
    (camera colours → rendered linear RGB, which also white-balances) → scaled so that a neutral white
    just saturating the most sensitive colour is 1.0 → sRGB.
    """
    e = (dn.astype(np.float32) - np.float32(cfg.black_level_dn)) / np.float32(cfg.gain_dn_per_e)
    sat = np.float32(cfg.saturation_capacity_e)
    if not cfg.is_colour:
        g = srgb_8bit(e / sat)
        return np.repeat(g[..., None] if g.ndim == 2 else g[..., :1], 3, axis=2)
    cam = demosaic_mod.demosaic(e, cfg.cfa, cfg.demosaic) if e.ndim == 2 else e
    try:
        m = response_for(cfg, optics, n_channels if not optics.spectral else 3)
    except UserError:
        m = np.eye(3)
    if m.shape != (3, 3):
        m = np.eye(3)
    minv = (np.linalg.inv(m) * float(m.sum(axis=1).max()) / float(sat)).astype(np.float32)
    out = np.empty(cam.shape[:2] + (3,), np.uint8)
    for c in range(3):  # per-channel multiply-adds: much faster than an (N, 3) @ (3, 3) matmul
        lin = cam[..., 0] * minv[c, 0]
        lin += cam[..., 1] * minv[c, 1]
        lin += cam[..., 2] * minv[c, 2]
        out[..., c] = srgb_8bit(lin)
    return out
