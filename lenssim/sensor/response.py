"""The sensor's linear response to the rendered channels: what the radiometry, CFA and QE stages build.

- :func:`response_for` — the (K, C) matrix of detected photo-electrons per joule of each rendered
  channel's band energy, for each sensor colour k (QE × colour filter, :mod:`lenssim.sensor.qe`), or
  with the qe stage off the ideal detector (QE = 1, ideal filters: λ/(hc) per channel).
- :func:`photon_input_energy_j` — the energy of one photon of each rendered channel (J), which turns
  an input already in photons per pixel (radiometry stage off) into the joules the matrix expects.

Both validate the rendered channels against the sensor (one channel per sensor colour for spectral
renders; the optics' bands for RGB renders) with one-line :class:`lenssim.base.errors.UserError` messages.
"""

from __future__ import annotations

import functools

import numpy as np

from lenssim.base.errors import UserError
from lenssim.sensor.qe import check_overlap, response_matrix
from lenssim.sensor.radiometry import PLANCK_H, SPEED_OF_LIGHT_C


def response_for(cfg, optics, n_channels: int, qe: bool | None = None) -> np.ndarray:
    """(K, C) matrix turning rendered channels into detected photons per joule (or a dimensionless
    selection when ``optics.spectral``); validates that the curves overlap the rendered range.

    cfg         a :class:`lenssim.sensor.config.SensorConfig`; optics a
                :class:`lenssim.sensor.pipeline.Optics`; n_channels C ≥ 1, the rendered channels.
    qe          use the QE and filter curves (True) or the ideal detector (False); None: the sensor's
                ``[stages] qe`` toggle.
    """
    k = cfg.n_colours
    if optics.spectral:
        if n_channels != k:
            raise UserError(f"spectral sensor input must have {k} channel(s), one per sensor colour (got {n_channels})")
        return np.eye(k)
    bands = tuple(optics.channel_bands_m)
    if len(bands) != n_channels:
        if n_channels == 1 and len(bands) == 3:
            bands = ((min(b[0] for b in bands), max(b[1] for b in bands)),)
        else:
            raise UserError(f"radiance has {n_channels} channels but the optics define {len(bands)} bands")
    lam = np.array([0.5 * (lo + hi) for lo, hi in bands])
    if not (cfg.stage("qe") if qe is None else qe):
        ph = lam / (PLANCK_H * SPEED_OF_LIGHT_C)
        if k == 1:
            return ph[None, :]
        if n_channels != 3:
            raise UserError("a colour sensor with the qe stage off needs 3 rendered channels")
        return np.diag(ph)
    lo, hi = min(b[0] for b in bands), max(b[1] for b in bands)
    curves = {"sensor.qe_curve": cfg.qe}
    if cfg.is_colour:
        curves.update(
            {f"sensor.filter_curves.{c}": f for c, f in zip("RGB", cfg.filters, strict=True) if f is not None}
        )
    check_overlap(curves, lo, hi)
    return _response_cached(cfg.qe, cfg.filters, bands)


@functools.lru_cache(maxsize=32)
def _response_cached(qe, filters, bands):
    return response_matrix(qe, list(filters), bands)


def photon_input_energy_j(optics, n_channels: int) -> float | np.ndarray:
    """J per input unit when the input is photons per pixel: hc/λ as a (1, C) row, λ each channel's
    band centre (the mean of all band centres for a single channel); 1.0 for spectral renders, whose
    input is already detected-photon radiance."""
    if optics.spectral:
        return 1.0
    lam = (
        np.array([0.5 * (lo + hi) for lo, hi in optics.channel_bands_m][:n_channels])
        if n_channels > 1
        else np.array([np.mean(optics.channel_centres_m)])
    )
    return (PLANCK_H * SPEED_OF_LIGHT_C / lam)[None, :]
