"""The sensor's deterministic part on Dr.Jit arrays: the expected raw DN of a radiance image, a
differentiable function of the radiance, the conversion gain, the black level and the exposure
(``lenssim.grad``'s ``sensor.*`` parameters, issue 27).

The expectation of :func:`lenssim.sensor.pipeline.simulate`'s stages (:mod:`lenssim.sensor.stages`)
with the temporal noise averaged out (shot and read noise have a mean of zero about the signal) and
the fixed patterns held (PRNU, DSNU, the row and column offsets: drawn from the sensor's seed, so
they are the frame's own), per pixel and output colour k:

    e = (1 + p)·t·Σ_c m[k, c]·L_c + I_dark·t + d       (e⁻; clipped at the full well)
    y = K·e + b + r                                    (DN; clipped to 0 … 2^bits − 1)

with L_c the radiance of rendered channel c (W·m⁻²·sr⁻¹), m the photo-electrons per unit radiance
and second (the QE × filter response times the camera equation's étendue,
:func:`lenssim.sensor.radiometry.geometric_factor` at t = 1 s; with the radiometry stage off the
input is photons and m does not scale with t), t the exposure (s), p the PRNU, I_dark the dark
current at the sensor's temperature (e⁻/s), d the DSNU (e⁻), K the conversion gain (DN/e⁻), b the
black level (DN), r the row/column pattern (DN). A Bayer sensor gives each pixel its CFA colour's
k (one output channel), a monochrome one its one colour, a three-colour one without CFA all three.
Each stage switched off in ``[sensor.stages]`` drops its term, as in the pipeline.

That is the pipeline's frame with ``shot_noise`` and ``read_noise`` taken out and
``quantisation = false``, to float32 rounding (``tests/core/test_grad_sensor.py``). Where the noise
is on, the expectation of the clips differs from the clip of the expectation within a few σ of
the full well and of the ADC's ends; rounding to codes adds ±0.5 DN, zero-mean where the noise is
a DN or more. Blooming (charge spilled along columns) has no such per-pixel form and is refused.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from lenssim.sensor import cfa as cfa_mod
from lenssim.sensor.radiometry import geometric_factor
from lenssim.sensor.readout import dn_max
from lenssim.sensor.response import photon_input_energy_j, response_for
from lenssim.sensor.stages import FrameRandom

#: The sensor keys the expectation is differentiated in (``lenssim.grad``), each in its scene unit.
PARAMETERS = ("sensor.gain_dn_per_e", "sensor.black_level_dn", "sensor.exposure_ms")


@dataclasses.dataclass(frozen=True)
class HeldSensor:
    """What of a sensor's frame does not move with the parameters, per pixel (row major, W·H):

    weights      (K, C, W·H) float32: e⁻ per unit radiance of channel c at output colour k, per
                 second of exposure (``scales_with_exposure``) or per frame (radiometry off), the
                 PRNU folded in
    dark_e_per_s I_dark at the sensor's temperature (0 with the stage off)
    dsnu_e       (W·H,) float32 or None; row_col_dn (W·H,) float32 or None
    full_well_e  the clip of the collected charge (None: the stage off); top_dn: the ADC's top code
    """

    weights: np.ndarray
    scales_with_exposure: bool
    dark_e_per_s: float
    dsnu_e: np.ndarray | None
    row_col_dn: np.ndarray | None
    full_well_e: float | None
    top_dn: float

    @property
    def colours(self) -> int:
        """The output channels: 1 for a Bayer or monochrome sensor, 3 for a three-colour one."""
        return int(self.weights.shape[0])


def held_sensor(cfg, optics, shape: tuple[int, int], n_channels: int) -> HeldSensor:
    """The :class:`HeldSensor` of sensor ``cfg`` (:class:`~lenssim.sensor.config.SensorConfig`) behind
    ``optics`` (:class:`~lenssim.sensor.pipeline.Optics`) for a radiance image of ``shape`` (H, W) with
    ``n_channels`` channels; a ValueError for blooming."""
    if cfg.blooming and cfg.stage("full_well"):
        raise ValueError("grad: a sensor with blooming has no per-pixel expectation (set sensor.blooming = false)")
    H, W = shape
    response = response_for(cfg, optics, n_channels, qe=cfg.stage("qe"))  # (K, C) e⁻ per J
    scales = cfg.stage("radiometry")
    per_unit: float | np.ndarray  # J per unit of the input: per second (radiometry), or per photon
    if scales:
        per_unit = geometric_factor(optics.f_number, optics.magnification, cfg.pixel_area_m2, cfg.fill_factor, 1.0)
    else:
        per_unit = photon_input_energy_j(optics, n_channels)
    m = np.asarray(response * per_unit, np.float64)  # (K, C)
    if cfg.is_colour and cfg.stage("cfa"):
        site = cfa_mod.colour_index(cfg.cfa, (H, W)).ravel()
        weights = m[site].T[None]  # (1, C, W·H): each pixel its CFA colour's row
    else:
        weights = np.repeat(m[:, :, None], H * W, axis=2)  # (K, C, W·H)
    rng = FrameRandom(0, 0, cfg.seed)  # the fixed patterns depend on the sensor's seed alone
    if cfg.stage("prnu") and cfg.prnu > 0:
        weights = weights * np.asarray(rng.pattern("prnu", (H, W), cfg.prnu), np.float64).ravel()
    dsnu = rng.pattern("dsnu", (H, W), cfg.dsnu_e) if cfg.stage("dsnu") and cfg.dsnu_e > 0 else None
    row_col = rng.pattern("rowcol", (H, W), cfg.row_noise_dn, cfg.col_noise_dn) if cfg.stage("row_col_noise") else None
    return HeldSensor(
        np.ascontiguousarray(weights, np.float32),
        scales,
        float(cfg.dark_current_at_temp()) if cfg.stage("dark_current") else 0.0,
        None if dsnu is None else np.asarray(dsnu, np.float32).ravel(),
        None if row_col is None else np.asarray(row_col, np.float32).ravel(),
        float(cfg.full_well_e) if cfg.stage("full_well") else None,
        float(dn_max(cfg.bit_depth)),
    )


def expected_dn(held: HeldSensor, channels: list, gain_dn_per_e: Any, black_level_dn: Any, exposure_s: Any) -> list:
    """The expected raw DN (:data:`HeldSensor.colours` Dr.Jit arrays of W·H, row major) of the
    radiance ``channels`` (Dr.Jit float arrays of W·H, W·m⁻²·sr⁻¹ or the pipeline's input unit);
    ``gain_dn_per_e`` (DN/e⁻), ``black_level_dn`` (DN) and ``exposure_s`` (s) floats or Dr.Jit
    scalars (AD variables). Differentiable in all of them, the clips' kinks apart."""
    import drjit as dr

    Float = type(channels[0])
    out = []
    for k in range(held.colours):
        photo = channels[0] * Float(held.weights[k, 0])
        for c in range(1, len(channels)):
            photo = dr.fma(channels[c], Float(held.weights[k, c]), photo)
        e = photo * exposure_s if held.scales_with_exposure else photo
        if held.dark_e_per_s:
            e = e + held.dark_e_per_s * exposure_s
        if held.full_well_e is not None:  # the full well clips the collected charge
            e = dr.minimum(e, held.full_well_e)
        if held.dsnu_e is not None:
            e = e + Float(held.dsnu_e)
        y = e * gain_dn_per_e + black_level_dn
        if held.row_col_dn is not None:
            y = y + Float(held.row_col_dn)
        out.append(dr.clip(y, 0.0, held.top_dn))
    return out
