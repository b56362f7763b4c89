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

    weights      float32 e⁻ per unit radiance of channel c at output colour k, per second of
                 exposure (``scales_with_exposure``) or per frame (radiometry off): (1, C, W·H),
                 each pixel its CFA colour's, for a Bayer sensor; (K, C, 1), one for all pixels,
                 otherwise
    prnu_gain    (W·H,) float32, 1 + p, or None; dark_e_per_s: I_dark at the sensor's
                 temperature (0 with the stage off)
    dsnu_e       (W·H,) float32 or None; row_col_dn (W·H,) float32 or None
    full_well_e  the clip of the collected charge (None: the stage off); top_dn: the ADC's top code
    """

    weights: np.ndarray
    scales_with_exposure: bool
    prnu_gain: np.ndarray | None
    dark_e_per_s: float
    dsnu_e: np.ndarray | None
    row_col_dn: np.ndarray | None
    full_well_e: float | None
    top_dn: float
    #: the arrays on the device, by array type: copied once for every evaluation of a fit
    _device: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    @property
    def colours(self) -> int:
        """The output channels: 1 for a Bayer or monochrome sensor, 3 for a three-colour one."""
        return int(self.weights.shape[0])

    def on_device(self, Float) -> dict:
        """The held arrays as ``Float`` arrays (``weights`` as a (K, C) nested list; None stays None)."""
        if Float not in self._device:
            w = self.weights
            self._device[Float] = {
                "weights": [[Float(w[k, c]) for c in range(w.shape[1])] for k in range(w.shape[0])],
                **{
                    name: None if getattr(self, name) is None else Float(getattr(self, name))
                    for name in ("prnu_gain", "dsnu_e", "row_col_dn")
                },
            }
        return self._device[Float]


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
        weights = m[:, :, None]  # (K, C, 1): every pixel alike
    rng = FrameRandom(0, 0, cfg.seed)  # the fixed patterns depend on the sensor's seed alone
    prnu = rng.pattern("prnu", (H, W), cfg.prnu) if cfg.stage("prnu") and cfg.prnu > 0 else None
    dsnu = rng.pattern("dsnu", (H, W), cfg.dsnu_e) if cfg.stage("dsnu") and cfg.dsnu_e > 0 else None
    row_col = rng.pattern("rowcol", (H, W), cfg.row_noise_dn, cfg.col_noise_dn) if cfg.stage("row_col_noise") else None
    return HeldSensor(
        np.ascontiguousarray(weights, np.float32),
        scales,
        None if prnu is None else np.asarray(prnu, np.float32).ravel(),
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

    device = held.on_device(type(channels[0]))
    out = []
    for weights in device["weights"]:
        photo = channels[0] * weights[0]
        for c in range(1, len(channels)):
            photo = dr.fma(channels[c], weights[c], photo)
        if device["prnu_gain"] is not None:  # after the photo-electrons, as the pipeline's stage
            photo = photo * device["prnu_gain"]
        e = photo * exposure_s if held.scales_with_exposure else photo
        if held.dark_e_per_s:
            e = e + held.dark_e_per_s * exposure_s
        if held.full_well_e is not None:  # the full well clips the collected charge
            e = dr.minimum(e, held.full_well_e)
        if device["dsnu_e"] is not None:
            e = e + device["dsnu_e"]
        y = e * gain_dn_per_e + black_level_dn
        if device["row_col_dn"] is not None:
            y = y + device["row_col_dn"]
        out.append(dr.clip(y, 0.0, held.top_dn))
    return out
