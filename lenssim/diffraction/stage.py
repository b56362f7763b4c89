"""The ``diffraction`` frame stage (:mod:`lenssim.stages`): ``[lens.diffraction]`` as a convolution of
the linear image with each channel's PSF, before the sensor (and before the lens warp, so that
in warp mode it runs on the supersampled ideal image, whose pixels are smaller).

Scale of the PSF: the working f-number N = z′/D and the pitch of the image it is applied to,
p = z′/f_x of ``ctx.request.camera`` (the supersampled ideal camera in warp mode; p_y = z′/f_y;
skew is ignored). Per camera model (:func:`aperture_of`):

- thin lens: D = camera.aperture_diameter_m, z′ = camera.sensor_distance_m; blades/rotation of
  the camera (the polygon the ray generation samples);
- pinhole: D = camera.pinhole_diameter_m (0, the ideal pinhole, is refused: it has no opening
  to diffract at), z′ = the focal length; a circular opening;
- lens system: N = its real working f-number (lenssystem LensSystemCamera.working_f_number, as
  the sensor stage uses), z′ = camera.sensor_distance_m, D = z′/N; the stop's blades and
  rotation (the exit pupil images the stop without turning it, up to the point symmetry of the PSF);
- orthographic / weak perspective: refused.

The channels' spectra: :func:`channel_spectra` (see :mod:`lenssim.diffraction.config`). In a
spectral variant with a [sensor] each channel is one sensor colour, integrated over 360–830 nm
(the specfilm range) weighted by QE·T_k·λ; without a sensor the channels are treated as R, G, B
at the configured wavelengths.

Other models ("pupil", "fresnel") register a builder in :data:`MODEL_BUILDERS`:
``builder(scene, cfg) -> Stage | None``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.diffraction import optics
from lenssim.diffraction.config import DEFAULT_WAVELENGTHS_M, DiffractionConfig
from lenssim.diffraction.psf import OTF, Aperture, ChannelSpectrum
from lenssim.errors import ConfigError
from lenssim.stages import Stage

KEY = "lens.diffraction"
#: Wavelength step (m) of a band integral: the PSF scales with λ, so 5 nm steps over a 100 nm band
#: (21 samples) change the integrated PSF by < 1e-5.
BAND_STEP_M = 5e-9
#: Spectral-variant band of a sensor colour (Mitsuba's specfilm range in lenssim.sensor.qe).
SPECTRAL_BAND_M = (360e-9, 830e-9)
#: The PSF array (truth measurements, ``write_psf``) spans this many first-dark-ring radii.
PSF_ARRAY_RINGS = 5.0
CHANNEL_NAMES = ("R", "G", "B")

#: model -> builder(scene, cfg) -> Stage | None, for models beyond "airy" (other modules add theirs).
MODEL_BUILDERS: dict = {}


def _pupil_builder(scene, cfg):
    from lenssim.diffraction.pupil_stage import build

    return build(scene, cfg)


MODEL_BUILDERS["pupil"] = _pupil_builder


def _fresnel_builder(scene, cfg):
    from lenssim.diffraction.fresnel_stage import build

    return build(scene, cfg)


MODEL_BUILDERS["fresnel"] = _fresnel_builder


@dataclasses.dataclass(frozen=True)
class ApertureGeometry:
    """What sets the PSF's scale: aperture diameter D (m), sensor distance z′ (m), working
    f-number N = z′/D, the aperture's shape."""

    diameter_m: float
    sensor_distance_m: float
    f_number: float
    aperture: Aperture


def aperture_of(scene) -> ApertureGeometry:
    """The camera's diffracting aperture (module docstring); ConfigError naming the key otherwise."""
    camera, source = scene.camera, scene.source
    model = camera.model
    if camera.is_affine:
        raise ConfigError(source, KEY, f"needs a perspective camera: pinhole, thinlens or lens (model is {model!r})")
    z = camera.sensor_distance_m
    if not z or not math.isfinite(z):
        raise ConfigError(source, KEY, "needs the sensor distance: give camera.focal_length_mm (K alone has no "
                                       "physical scale)")
    if model == "lens":
        system = camera.lens_system
        n = float(system.working_f_number)
        return ApertureGeometry(z / n, z, n, Aperture(int(system.blades or 0), float(system.rotation_rad)))
    if model == "pinhole":
        d = float(camera.pinhole_diameter_m)
        if d <= 0.0:
            raise ConfigError(source, KEY, "an ideal pinhole (camera.pinhole_diameter_mm = 0) has no opening to "
                                           "diffract at: give camera.pinhole_diameter_mm > 0")
        return ApertureGeometry(d, z, z / d, Aperture())
    d = float(camera.aperture_diameter_m or 0.0)
    if d <= 0.0:
        raise ConfigError(source, KEY, "needs the thin lens's aperture (camera.f_number or aperture_diameter_mm)")
    blades = int(camera.aperture_blades or 0)
    return ApertureGeometry(d, z, z / d, Aperture(blades if blades >= 3 else 0, float(camera.aperture_rotation_rad)))


def _band_spectrum(lo: float, hi: float, qe, filt) -> ChannelSpectrum:
    """The band [lo, hi] sampled every BAND_STEP_M, weights QE·T·λ (photons per joule) × the
    trapezoid weights."""
    n = max(2, int(round((hi - lo) / BAND_STEP_M)) + 1)
    lam = np.linspace(lo, hi, n)
    trap = np.full(n, 1.0)
    trap[[0, -1]] = 0.5
    w = qe(lam) * (1.0 if filt is None else filt(lam)) * lam * trap
    if not np.any(w > 0):
        w = trap
    return ChannelSpectrum(tuple(float(x) for x in lam), tuple(float(x) for x in w), (lo, hi))


def channel_spectra(scene, cfg: DiffractionConfig, n_channels: int) -> list[ChannelSpectrum]:
    """Each image channel's wavelengths and weights (see :mod:`lenssim.diffraction.config`)."""
    if cfg.wavelengths_m is not None or scene.sensor is None:
        wl = cfg.wavelengths_m if cfg.wavelengths_m is not None else DEFAULT_WAVELENGTHS_M
        picked = [wl[1]] if n_channels == 1 else [wl[c % 3] for c in range(n_channels)]
        return [ChannelSpectrum((float(w),), (1.0,)) for w in picked]
    from lenssim.sensor.qe import DEFAULT_RGB_BANDS_M

    sensor = scene.sensor
    out = []
    for c in range(n_channels):
        if scene.render.spectral:  # channel c is sensor colour c
            filt = sensor.filters[c] if sensor.is_colour else None
            band = SPECTRAL_BAND_M
        else:  # channel c holds the radiance of its RGB band; the sensor colour that reads it is c
            filt = sensor.filters[c] if sensor.is_colour else None
            band = DEFAULT_RGB_BANDS_M[c % 3]
        spec = _band_spectrum(band[0], band[1], sensor.qe, filt)
        if not cfg.band_integrate:
            spec = ChannelSpectrum((spec.mean_wavelength_m,), (1.0,), spec.band_m)
        out.append(spec)
    return out


def psf_radius_px(geometry: ApertureGeometry, wavelength_m: float, pitch_m: float) -> int:
    """Radius (px) of the PSF array: PSF_ARRAY_RINGS first-dark-ring radii, at least 4 px."""
    r0 = float(optics.airy_first_zero_radius(wavelength_m, geometry.f_number))
    return max(4, int(math.ceil(PSF_ARRAY_RINGS * r0 / pitch_m)))


def _n_channels(scene) -> int:
    sensor = scene.sensor
    return 1 if (scene.render.spectral and sensor is not None and not sensor.is_colour) else 3


class DiffractionStage(Stage):
    """The Fraunhofer ("airy") PSF of the camera's aperture, convolved per channel (mirror edges,
    exact PSF through its transfer function: :mod:`lenssim.diffraction.psf`, ``convolve``)."""

    name = "diffraction"
    timing_key = "diffraction"  # its own row in render.timings_s / render --profile

    def __init__(self, cfg: DiffractionConfig, geometry: ApertureGeometry, spectra: list, source=None):
        self.cfg, self.geometry, self.spectra, self.source = cfg, geometry, spectra, source
        self.applied = None   # filled by apply: (OTFs, pitch (p_x, p_y) m, spectra)
        self.applied_to = None
        self.psf_file = None  # not known here: the frame writer puts the file name in the truth
        self.extra_exr = None  # write_psf: {"psf": ({"R": psf, ...}, truth key path)} for the writer

    @classmethod
    def from_scene(cls, scene):
        cfg = getattr(scene, "diffraction", None)
        if cfg is None or cfg.is_identity:
            return None
        if cfg.model != "airy":
            builder = MODEL_BUILDERS.get(cfg.model)
            if builder is None:
                raise ConfigError(scene.source, f"{KEY}.model", f"model {cfg.model!r} has no stage here")
            return builder(scene, cfg)
        geometry = aperture_of(scene)
        spectra = channel_spectra(scene, cfg, _n_channels(scene))
        camera = scene.camera
        pitch = geometry.sensor_distance_m / max(camera.fx, camera.fy)
        lam = max(s.max_wavelength_m for s in spectra)
        r = psf_radius_px(geometry, lam, pitch)
        if (2 * r + 1) ** 2 > camera.width * camera.height:
            r0 = float(optics.airy_first_zero_radius(lam, geometry.f_number)) / pitch
            raise ConfigError(scene.source, KEY,
                              f"the PSF (first dark ring {r0:.3g} px, array {2 * r + 1}x{2 * r + 1} px at f/"
                              f"{geometry.f_number:.3g}) needs more memory than the frame ({camera.width}x"
                              f"{camera.height} px): lower the f-number or raise the resolution")
        return cls(cfg, geometry, spectra, scene.source)

    # -- the image step ------------------------------------------------------------------
    def pitch_of(self, camera) -> tuple[float, float]:
        """(p_x, p_y) m of the image rendered by ``camera``: z′/f_x, z′/f_y."""
        z = self.geometry.sensor_distance_m
        return z / camera.fx, z / camera.fy

    def make_otf(self, spectrum):
        """The OTF of one channel's spectrum (a subclass's model overrides it: fresnel)."""
        return OTF(self.geometry.aperture, spectrum, self.geometry.f_number)

    def apply(self, image, ctx):
        from lenssim.diffraction import convolve

        img = convolve.host_image(image)
        h, w, nc = img.shape
        pitch = self.pitch_of(ctx.request.camera)
        spectra = self.spectra if len(self.spectra) == nc else channel_spectra(ctx.scene, self.cfg, nc)
        otfs = [self.make_otf(s) for s in spectra]
        from lenssim.diffraction.psf import image_transfer  # the render integrated its pixels already

        if self.geometry.aperture.is_circle:  # mirror-symmetric in x and y: the DCT path
            nu_x, nu_y = convolve.dct_frequencies(h, w, pitch)
            out = convolve.convolve_transfer_dct(img, [image_transfer(o, nu_x, nu_y) for o in otfs])
        else:
            nu_x, nu_y = convolve.fft_frequencies(h, w, pitch)
            out = convolve.convolve_transfer_fft(img, [image_transfer(o, nu_x, nu_y) for o in otfs])
        self.applied = (otfs, pitch, spectra)
        self.applied_to = ("output image" if ctx.request.camera is ctx.camera
                           else "supersampled ideal image (before the lens warp)")
        if self.cfg.write_psf:  # written by lenssim.pipeline.write_outputs as <stem>_psf.exr
            names = CHANNEL_NAMES if nc == 3 else ("Y",) * nc
            planes = {names[c]: self.psf(c).astype(np.float32) for c in range(nc)}
            if nc == 1:
                planes = {"Y": planes["Y"]}
            self.extra_exr = {"psf": (planes, ("diffraction", "psf_file"))}
        return out

    def psf(self, channel: int):
        """The applied PSF of ``channel`` as a (2r + 1)² array (axis 0 = y), pixels of the applied
        image (after :meth:`apply`); r: :func:`psf_radius_px` of the longest wavelength of all channels,
        so every channel's array has one size."""
        from lenssim.diffraction.psf import psf_array

        otfs, pitch, spectra = self.applied
        r = psf_radius_px(self.geometry, max(s.max_wavelength_m for s in spectra), min(pitch))
        return psf_array(otfs[channel], pitch, r)

    def truth(self, ctx):
        from lenssim.diffraction.truth import diffraction_truth

        return {"diffraction": diffraction_truth(self)}
