"""The sensor pipeline: rendered radiance (H, W, C) → raw DN, electrons, preview and statistics.

:func:`simulate` checks its input and runs the sensor's stages (:mod:`lenssim.sensor.stages`) in their
fixed physical order, each switchable in the sensor file's ``[stages]`` table:

1. radiometry, cfa     — photon collection: camera equation E = L·π/(4N²(1+|m|)²) over the pixel
                         area, fill factor and exposure time (:mod:`lenssim.sensor.radiometry`; off:
                         the input is already photons per pixel per rendered channel); a Bayer sensor
                         samples one colour per pixel (:mod:`lenssim.sensor.cfa`; off: every pixel sees
                         all three colours, a "3-chip" camera, and dn is (H, W, 3)).
2. qe, photoelectrons  — spectral QE × colour filter integrated over each rendered band (RGB variants)
                         or applied by ``specfilm`` (spectral variants) (:mod:`lenssim.sensor.qe`; off:
                         QE = 1, ideal filters); the mean photo-electrons.
3. prnu, dark_current, shot_noise, full_well — charge (:mod:`lenssim.sensor.noise`).
4. read_noise, dsnu, gain, row_col_noise, adc (quantisation) — readout (:mod:`lenssim.sensor.readout`).
5. preview             — demosaic, colour correction to linear sRGB, sRGB encoding
                         (:mod:`lenssim.sensor.preview`).

Random numbers: fixed patterns depend only on (cfg.seed, H, W); temporal noise on (seed, frame_index).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lenssim.base.errors import ConfigError, UserError
from lenssim.sensor import stages as stages_mod
from lenssim.sensor.blocks import for_row_blocks
from lenssim.sensor.config import SensorConfig
from lenssim.sensor.preview import make_preview  # noqa: F401  (public here too)
from lenssim.sensor.qe import DEFAULT_RGB_BANDS_M
from lenssim.sensor.response import response_for  # noqa: F401  (public here too)
from lenssim.sensor.stages import FrameRandom, SensorState

#: The frame statistics' keys in the order the truth JSON lists them (stage-defined keys follow).
FRAME_STATS_ORDER = (
    "exposure_s",
    "f_number",
    "magnification",
    "seed",
    "frame_index",
    "sensor_seed",
    "width",
    "height",
    "mean_photoelectrons_e",
    "dark_signal_e",
    "mean_electrons_e",
    "mean_dn",
    "clipped_full_well_px",
    "clipped_adc_high_px",
    "clipped_adc_low_px",
    "clipped_full_well_fraction",
    "clipped_adc_high_fraction",
    "clipped_adc_low_fraction",
    "saturation_capacity_e",
)


@dataclasses.dataclass(frozen=True)
class Optics:
    """What the sensor needs to know about the optics and the render.

    f_number        N (> 0); a pinhole's N = image distance / pinhole diameter.
    magnification   |m| of a thin lens focused at a finite distance, m = f/(z_f − f); 0 for pinhole or
                    infinity focus.
    channel_bands_m (lo, hi) in m for each rendered channel (RGB variants; default R 600–700,
                    G 500–600, B 400–500 nm). A channel's radiance is taken as flat over its band.
    spectral        True when the render used ``specfilm`` with :func:`lenssim.sensor.qe.specfilm_responses`:
                    each channel is then one sensor colour's detected-photon radiance (e⁻·s⁻¹·m⁻²·sr⁻¹).
    """

    f_number: float
    magnification: float = 0.0
    channel_bands_m: tuple = DEFAULT_RGB_BANDS_M
    spectral: bool = False

    @classmethod
    def from_centres(cls, f_number: float, centres_m, magnification: float = 0.0, width_m: float = 100e-9):
        """Optics whose rendered channels are bands of ``width_m`` around the given centre wavelengths (m)."""
        bands = tuple((c - width_m / 2, c + width_m / 2) for c in centres_m)
        return cls(f_number, magnification, bands)

    @property
    def channel_centres_m(self) -> tuple[float, ...]:
        return tuple(0.5 * (lo + hi) for lo, hi in self.channel_bands_m)


@dataclasses.dataclass
class SensorFrame:
    """One simulated raw frame.

    dn         (H, W) uint16 (bit depth ≤ 16) or uint32: the raw mosaic in DN (value = DN); (H, W, 3)
               if the cfa stage is off on a colour sensor; float32 if quantisation is off.
    electrons  (H, W) float32: collected charge after the full-well clip, e⁻ (before read noise).
    preview    (H, W, 3) uint8 sRGB, demosaiced and colour corrected (None if not asked for).
    stats      dict for the truth JSON (clipped pixel counts, means, exposure, …).
    """

    dn: np.ndarray
    electrons: np.ndarray
    preview: np.ndarray | None
    stats: dict


def _check_radiance(radiance) -> np.ndarray:
    a = np.asarray(radiance)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise UserError(f"sensor input must be an (H, W, C) image (got shape {a.shape})")
    a = a.astype(np.float32, copy=False)
    # min and max per row band (NaN propagates through both): no full-size masks when all is well
    ranges = for_row_blocks(a.shape[0], lambda _, rows: (a[rows].min(), a[rows].max()), a.size) if a.size else []
    if all(np.isfinite(lo) and np.isfinite(hi) and lo >= 0 for lo, hi in ranges):
        return a
    if not np.isfinite(a).all():
        raise UserError("sensor input radiance contains NaN or inf")
    raise UserError("sensor input radiance is negative somewhere")


def simulate(
    radiance: np.ndarray,
    cfg: SensorConfig,
    optics: Optics,
    exposure_s: float | None = None,
    seed: int = 0,
    frame_index: int = 0,
    preview: bool = True,
    stages=stages_mod.DEFAULT_ORDER,
) -> SensorFrame:
    """Turn an (H, W, C) radiance image into one raw frame of sensor ``cfg``.

    radiance    float32 (H, W, C), W·m⁻²·sr⁻¹ per channel band (RGB variants) or detected-photon
                radiance per sensor colour (``optics.spectral``); ≥ 0, finite.
    exposure_s  exposure time T in s (> 0); None: the sensor's ``exposure_ms``.
    seed, frame_index  select the temporal noise; the fixed patterns depend only on ``cfg.seed``.
    preview     make the sRGB preview (the preview stage).
    stages      the stages to run, in order: names in :data:`lenssim.sensor.stages.REGISTRY` or
                :class:`~lenssim.sensor.stages.SensorStep` objects (default: all built-in ones,
                :data:`~lenssim.sensor.stages.DEFAULT_ORDER`), checked by
                :func:`~lenssim.sensor.stages.resolve`.
    """
    t = cfg.exposure_s if exposure_s is None else float(exposure_s)
    if not t > 0 or not np.isfinite(t):
        raise ConfigError(None, "sensor.exposure_ms", f"exposure must be > 0 (got {t * 1e3:g} ms)")
    if not optics.f_number > 0:
        raise ConfigError(None, "camera.f_number", f"must be > 0 (got {optics.f_number})")
    pipeline = stages_mod.resolve(stages)
    radiance = _check_radiance(radiance)
    h, w = radiance.shape[:2]
    state = SensorState(cfg, optics, t, radiance, want_preview=preview)
    stages_mod.run(pipeline, state, FrameRandom(int(seed), int(frame_index), cfg.seed))
    dn, electrons = state.dn, state.electrons
    assert dn is not None and electrons is not None  # resolve() requires stages that make both
    n_fw, n_high = state.stats.get("clipped_full_well_px", 0), state.stats.get("clipped_adc_high_px", 0)
    frame_stats = {
        "exposure_s": t,
        "f_number": optics.f_number,
        "magnification": optics.magnification,
        "seed": int(seed),
        "frame_index": int(frame_index),
        "sensor_seed": cfg.seed,
        "width": w,
        "height": h,
        "mean_electrons_e": float(electrons.mean(dtype=np.float64)),
        "mean_dn": float(dn.mean(dtype=np.float64)),
        "saturation_capacity_e": cfg.saturation_capacity_e,
    }
    merged = {**state.stats, **frame_stats}  # the stages' own statistics, then the frame's
    stats = {k: merged[k] for k in FRAME_STATS_ORDER if k in merged}
    stats.update((k, v) for k, v in merged.items() if k not in stats)
    if n_fw or n_high:
        stats["warning"] = f"{n_fw} px clipped at full well, {n_high} px at the ADC top code"
    return SensorFrame(dn=dn, electrons=electrons.astype(np.float32, copy=False), preview=state.preview, stats=stats)
