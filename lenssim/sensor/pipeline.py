"""The sensor pipeline: rendered radiance (H, W, C) → raw DN, electrons, preview and statistics.

Stages, in this fixed physical order (each switchable in the sensor file's ``[stages]`` table):

1. radiometry  — camera equation E = L·π/(4N²(1+|m|)²) and photons over the pixel area, fill factor
                 and exposure time (:mod:`lenssim.sensor.radiometry`). Off: the input is already
                 photons per pixel per rendered channel.
2. qe          — spectral QE × colour filter integrated over each rendered band (RGB variants) or
                 applied by ``specfilm`` (spectral variants) (:mod:`lenssim.sensor.qe`). Off: QE = 1,
                 ideal filters.
   cfa         — a Bayer sensor samples one colour per pixel (:mod:`lenssim.sensor.cfa`). Off: every
                 pixel sees all three colours (a "3-chip" camera; dn is then (H, W, 3)).
3. prnu, dark_current, shot_noise, full_well — charge (:mod:`lenssim.sensor.noise`).
4. read_noise, dsnu, row_col_noise, quantisation — readout (:mod:`lenssim.sensor.readout`).
5. preview     — demosaic, colour correction to linear sRGB, sRGB encoding (:mod:`lenssim.sensor.demosaic`).

Random numbers: fixed patterns depend only on (cfg.seed, H, W); temporal noise on (seed, frame_index).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from lenssim.errors import ConfigError, UserError
from lenssim.sensor import cfa as cfa_mod
from lenssim.sensor import demosaic as demosaic_mod
from lenssim.sensor import noise, readout
from lenssim.sensor.config import SensorConfig
from lenssim.sensor.qe import DEFAULT_RGB_BANDS_M, check_overlap, response_matrix
from lenssim.sensor.radiometry import PLANCK_H, SPEED_OF_LIGHT_C, geometric_factor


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


@functools.lru_cache(maxsize=8)
def _pattern(kind: str, seed: int, shape: tuple, a: float, b: float = 0.0):
    if kind == "prnu":
        p = noise.prnu_gain(seed, shape, a)
    elif kind == "dsnu":
        p = noise.dsnu_offset(seed, shape, a)
    else:
        p = readout.row_column_pattern(seed, shape, a, b)
    if p is not None:
        p.setflags(write=False)
    return p


def response_for(cfg: SensorConfig, optics: Optics, n_channels: int) -> np.ndarray:
    """(K, C) matrix turning rendered channels into detected photons per joule (or a dimensionless
    selection when ``optics.spectral``); validates that the curves overlap the rendered range."""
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
    if not cfg.stage("qe"):
        ph = lam / (PLANCK_H * SPEED_OF_LIGHT_C)
        if k == 1:
            return ph[None, :]
        if n_channels != 3:
            raise UserError("a colour sensor with the qe stage off needs 3 rendered channels")
        return np.diag(ph)
    lo, hi = min(b[0] for b in bands), max(b[1] for b in bands)
    curves = {"sensor.qe_curve": cfg.qe}
    if cfg.is_colour:
        curves.update({f"sensor.filter_curves.{c}": f for c, f in zip("RGB", cfg.filters) if f is not None})
    check_overlap(curves, lo, hi)
    return _response_cached(cfg.qe, cfg.filters, bands)


@functools.lru_cache(maxsize=32)
def _response_cached(qe, filters, bands):
    return response_matrix(qe, list(filters), bands)


def mean_photoelectrons(radiance: np.ndarray, cfg: SensorConfig, optics: Optics, exposure_s: float) -> np.ndarray:
    """Stages 1–2 (+ CFA sampling): mean photo-electrons per pixel, (H, W) or (H, W, 3) float32."""
    h, w, c = radiance.shape
    m = response_for(cfg, optics, c)
    if cfg.stage("radiometry"):
        g = geometric_factor(optics.f_number, optics.magnification, cfg.pixel_area_m2, cfg.fill_factor, exposure_s)
    else:  # input is photons per pixel per channel: undo the λ/(hc) per channel
        g = 1.0
        if not optics.spectral:
            lam = np.array([0.5 * (lo + hi) for lo, hi in optics.channel_bands_m][:c]) if c > 1 else \
                np.array([np.mean(optics.channel_centres_m)])
            m = m * (PLANCK_H * SPEED_OF_LIGHT_C / lam)[None, :]
    mg = (m * g).astype(np.float32)
    if cfg.is_colour and cfg.stage("cfa"):
        block = cfa_mod.pattern_block(cfg.cfa)
        out = np.empty((h, w), np.float32)
        for dy in (0, 1):
            for dx in (0, 1):
                row = mg[block[dy, dx]]
                sub = radiance[dy::2, dx::2]
                acc = sub[..., 0] * row[0]
                for j in range(1, c):
                    acc += sub[..., j] * row[j]
                out[dy::2, dx::2] = acc
        return out
    if mg.shape[0] == 1:
        acc = radiance[..., 0] * mg[0, 0]
        for j in range(1, c):
            acc += radiance[..., j] * mg[0, j]
        return acc
    return (radiance.reshape(-1, c) @ mg.T).reshape(h, w, mg.shape[0])


def _check_radiance(radiance) -> np.ndarray:
    a = np.asarray(radiance)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise UserError(f"sensor input must be an (H, W, C) image (got shape {a.shape})")
    a = a.astype(np.float32, copy=False)
    if not np.isfinite(a).all():
        raise UserError("sensor input radiance contains NaN or inf")
    if (a < 0).any():
        raise UserError("sensor input radiance is negative somewhere")
    return a


def simulate(radiance: np.ndarray, cfg: SensorConfig, optics: Optics, exposure_s: float | None = None,
             seed: int = 0, frame_index: int = 0, preview: bool = True) -> SensorFrame:
    """Turn an (H, W, C) radiance image into one raw frame of sensor ``cfg``.

    radiance    float32 (H, W, C), W·m⁻²·sr⁻¹ per channel band (RGB variants) or detected-photon
                radiance per sensor colour (``optics.spectral``); ≥ 0, finite.
    exposure_s  exposure time T in s (> 0); None: the sensor's ``exposure_ms``.
    seed, frame_index  select the temporal noise; the fixed patterns depend only on ``cfg.seed``.
    """
    t = cfg.exposure_s if exposure_s is None else float(exposure_s)
    if not t > 0 or not np.isfinite(t):
        raise ConfigError(None, "sensor.exposure_ms", f"exposure must be > 0 (got {t * 1e3:g} ms)")
    if not optics.f_number > 0:
        raise ConfigError(None, "camera.f_number", f"must be > 0 (got {optics.f_number})")
    radiance = _check_radiance(radiance)
    h, w = radiance.shape[:2]
    e = mean_photoelectrons(radiance, cfg, optics, t)
    if e is radiance[..., 0] or not e.flags.writeable:
        e = e.copy()
    mean_photo = float(e.mean(dtype=np.float64))
    if cfg.stage("prnu") and cfg.prnu > 0:
        g = _pattern("prnu", cfg.seed, (h, w), cfg.prnu)
        e *= g if e.ndim == 2 else g[..., None]
    dark_e = cfg.dark_current_at_temp() * t if cfg.stage("dark_current") else 0.0
    if dark_e:
        e += np.float32(dark_e)
    if cfg.stage("shot_noise"):
        e = noise.shot_noise(e, seed, frame_index)
    n_fw = 0
    if cfg.stage("full_well"):
        e, n_fw = noise.full_well(e, cfg.full_well_e, cfg.blooming)
    electrons = e
    sig = e.copy()
    if cfg.stage("read_noise") and cfg.read_noise_e > 0:
        sig += readout.read_noise(sig.shape, cfg.read_noise_e, seed, frame_index)
    if cfg.stage("dsnu") and cfg.dsnu_e > 0:
        d = _pattern("dsnu", cfg.seed, (h, w), cfg.dsnu_e)
        sig += d if sig.ndim == 2 else d[..., None]
    pat = _pattern("rowcol", cfg.seed, (h, w), cfg.row_noise_dn, cfg.col_noise_dn) \
        if cfg.stage("row_col_noise") else None
    y = readout.to_dn(sig, cfg.gain_dn_per_e, cfg.black_level_dn, pat)
    del sig
    if cfg.bit_depth > 24:
        y = y.astype(np.float64)
    dn, n_high, n_low = readout.quantise(y, cfg.bit_depth, cfg.stage("quantisation"))
    del y
    npx = int(dn.size)
    stats = {
        "exposure_s": t, "f_number": optics.f_number, "magnification": optics.magnification,
        "seed": int(seed), "frame_index": int(frame_index), "sensor_seed": cfg.seed,
        "width": w, "height": h,
        "mean_photoelectrons_e": mean_photo, "dark_signal_e": float(dark_e),
        "mean_electrons_e": float(electrons.mean(dtype=np.float64)),
        "mean_dn": float(dn.mean(dtype=np.float64)),
        "clipped_full_well_px": n_fw, "clipped_adc_high_px": n_high, "clipped_adc_low_px": n_low,
        "clipped_full_well_fraction": n_fw / npx, "clipped_adc_high_fraction": n_high / npx,
        "clipped_adc_low_fraction": n_low / npx,
        "saturation_capacity_e": cfg.saturation_capacity_e,
    }
    if n_fw or n_high:
        stats["warning"] = f"{n_fw} px clipped at full well, {n_high} px at the ADC top code"
    pv = make_preview(dn, cfg, optics, radiance.shape[2]) if preview else None
    return SensorFrame(dn=dn, electrons=electrons.astype(np.float32, copy=False), preview=pv, stats=stats)


@functools.lru_cache(maxsize=1)
def _srgb_lut() -> np.ndarray:
    x = np.arange(65536, dtype=np.float64) / 65535.0
    v = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (v * 255.0 + 0.5).astype(np.uint8)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function on [0, 1] (clipped) → uint8, through a 16-bit table."""
    idx = np.multiply(linear, np.float32(65535.0), dtype=np.float32)
    np.clip(idx, 0, 65535, out=idx)
    idx += np.float32(0.5)
    return _srgb_lut()[idx.astype(np.uint16)]


def make_preview(dn: np.ndarray, cfg: SensorConfig, optics: Optics, n_channels: int = 3) -> np.ndarray:
    """Demosaiced, white-balanced, colour-corrected sRGB preview (H, W, 3) uint8.

    Raw DN → electrons (minus black level, / K) → demosaic → inverse of the sensor's response matrix
    (camera colours → rendered linear RGB, which also white-balances) → scaled so that a neutral white
    just saturating the most sensitive colour is 1.0 → sRGB.
    """
    e = (dn.astype(np.float32) - np.float32(cfg.black_level_dn)) / np.float32(cfg.gain_dn_per_e)
    sat = np.float32(cfg.saturation_capacity_e)
    if not cfg.is_colour:
        g = srgb_encode(e / sat)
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
        out[..., c] = srgb_encode(lin)
    return out
