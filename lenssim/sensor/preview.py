"""The preview (the last sensor stage): raw DN → demosaiced, white-balanced, colour-corrected sRGB.

Raw DN → electrons (minus black level, / K) → demosaic (:mod:`lenssim.sensor.demosaic`) → inverse of
the sensor's response matrix (camera colours → rendered linear RGB, which also white-balances) →
scaled so that a neutral white just saturating the most sensitive colour is 1.0 → sRGB (IEC 61966-2-1).
"""

from __future__ import annotations

import numpy as np

from lenssim.base.errors import UserError
from lenssim.base.srgb import srgb_8bit_into
from lenssim.sensor import demosaic as demosaic_mod
from lenssim.sensor.blocks import band_rows, for_row_blocks
from lenssim.sensor.config import SensorConfig
from lenssim.sensor.response import response_for

#: Rows of context above and below a band for the demosaic's 5×5 filters (even: the Bayer phase).
HALO = 2
#: Rows per band at least: the halo's extra filtering stays ≤ 2·HALO/PREVIEW_ROWS of the frame.
PREVIEW_ROWS = 32


def make_preview(dn: np.ndarray, cfg: SensorConfig, optics, n_channels: int = 3) -> np.ndarray:
    """Demosaiced, white-balanced, colour-corrected sRGB preview (H, W, 3) uint8.

    Raw DN → electrons (minus black level, / K) → demosaic → inverse of the sensor's response matrix
    (camera colours → rendered linear RGB, which also white-balances) → scaled so that a neutral white
    just saturating the most sensitive colour is 1.0 → sRGB.

    Everything runs in row bands on the sensor's thread pool: a band's electrons (with
    :data:`HALO` rows above and below for the demosaic's 5×5 filters), its camera-colour planes, then
    one output colour at a time into the 8-bit codes — the same codes as demosaicing the whole frame
    to (H, W, 3), multiplying by the matrix and encoding, with no frame-sized float arrays.
    """
    h, w = dn.shape[:2]
    k, b = np.float32(cfg.gain_dn_per_e), np.float32(cfg.black_level_dn)
    sat = np.float32(cfg.saturation_capacity_e)
    out = np.empty((h, w, 3), np.uint8)

    def electrons(rows):
        v = np.empty(dn[rows].shape, np.float32)
        v[...] = dn[rows]
        v -= b
        v /= k
        return v

    if not cfg.is_colour:

        def grey(_, rows):
            v = electrons(rows)
            if v.ndim == 3:
                v = np.ascontiguousarray(v[..., :1])
            v /= sat
            g = srgb_8bit_into(v, np.empty(v.shape, np.uint8))
            out[rows] = g if g.ndim == 3 else g[..., None]

        for_row_blocks(h, grey, dn.size, band_rows(w))
        return out
    try:
        m = response_for(cfg, optics, n_channels if not optics.spectral else 3)
    except UserError:
        m = np.eye(3)
    if m.shape != (3, 3):
        m = np.eye(3)
    minv = (np.linalg.inv(m) * float(m.sum(axis=1).max()) / float(sat)).astype(np.float32)
    if dn.ndim == 2 and cfg.demosaic not in demosaic_mod.METHODS:
        demosaic_mod.demosaic(dn[:2, :2], cfg.cfa, cfg.demosaic)  # the error for an unknown method
    halo = HALO if dn.ndim == 2 else 0

    def band(_, rows):
        lo, hi = max(0, rows.start - halo), min(h, rows.stop + halo)  # lo even: the same Bayer phase
        e = electrons(slice(lo, hi))
        n, off = rows.stop - rows.start, rows.start - lo
        if e.ndim == 3:  # three colours at every pixel (the cfa stage off)
            cam = [np.ascontiguousarray(e[off : off + n, :, c]) for c in range(3)]
        elif cfg.demosaic == "bilinear":
            cam = [plane[off : off + n] for plane in demosaic_mod.bilinear_planes(e, cfg.cfa)]
        else:  # each site's three colours gathered into contiguous planes (strided arithmetic is slow)
            cam = np.empty((3, n, w), np.float32)
            for dy, dx, src in demosaic_mod.malvar_sites(e, cfg.cfa):
                for j in range(3):
                    cam[j, dy::2, dx::2] = src[j][off : off + n][dy::2, dx::2]
        lin, term = np.empty((n, w), np.float32), np.empty((n, w), np.float32)
        codes = np.empty((3, n, w), np.uint8)
        for c in range(3):  # lin = Σ_j cam_j·minv[c, j], the channels added in order (float32)
            np.multiply(cam[0], minv[c, 0], out=lin)
            lin += np.multiply(cam[1], minv[c, 1], out=term)
            lin += np.multiply(cam[2], minv[c, 2], out=term)
            srgb_8bit_into(lin, codes[c])
        out[rows] = codes.transpose(1, 2, 0)

    for_row_blocks(h, band, dn.size, max(PREVIEW_ROWS, band_rows(w)))
    return out
