"""The sensor as the last frame stage (:mod:`lenssim.base.stage`): a thin wrapper of
:func:`lenssim.sensor.pipeline.simulate` (whose own steps, radiometry to ADC, are the sensor
model's business).

The image it gets is the radiance after the lens stages; it leaves that image as it is (the EXR
keeps the radiance) and puts its products on the frame: electrons (the EXR's ``electrons`` plane,
or ``electrons.R/G/B`` for a three-colour frame), the raw DN (``_raw.png`` / ``_raw.tiff``) and the
sRGB preview (the PNG). Its truth entry is ``sensor`` (the configuration, the frame statistics,
the raw encoding) and, in a
spectral render, the channels' names and unit (each channel is one sensor colour).
"""

from __future__ import annotations

from lenssim.base.errors import ConfigError
from lenssim.base.stage import Stage
from lenssim.camera import thinlens
from lenssim.sensor.blocks import prefetch
from lenssim.sensor.pipeline import Optics, simulate


class SensorStage(Stage):
    """[sensor]: radiance -> electrons, raw DN, preview, with the frame's seed (frame index 0)."""

    name = "sensor"
    timing_key = "sensor"

    def __init__(self, cfg):

        self.cfg = cfg
        self.stats = None
        self.n_channels = None
        prefetch()  # the sensor's first-frame imports overlap the render

    @classmethod
    def from_scene(cls, scene):
        if scene.sensor is None:
            return None
        if not scene.camera.f_number:
            raise ConfigError(
                scene.source,
                "camera.f_number",
                "is required with a [sensor] (the camera equation "
                "needs the f-number; a pinhole's is its aperture ratio)",
            )
        return cls(scene.sensor)

    @staticmethod
    def optics(camera, scene) -> Optics:
        """What the sensor of ``scene`` behind ``camera`` is told of the optics: the f-number and a
        thin lens's magnification (a lens system's working f-number: its film holds radiance ×
        relative illumination)."""
        m = (
            thinlens.magnification(camera.focal_length_m, camera.focus_distance_m)
            if camera.model == "thinlens"
            else 0.0
        )
        f_number = camera.f_number
        if camera.lens_system is not None:
            f_number, m = camera.lens_system.working_f_number, 0.0
        return Optics(f_number=f_number, magnification=m, spectral=scene.render.spectral)

    def apply(self, image, ctx):

        frame = simulate(
            image,
            self.cfg,
            self.optics(ctx.camera, ctx.scene),
            seed=ctx.seed,
            frame_index=ctx.frame_index,
        )
        ctx.electrons = frame.electrons  # written by formats.exr.electrons_channels
        ctx.raw = frame.dn
        ctx.preview = frame.preview
        self.stats = frame.stats
        self.n_channels = image.shape[2]
        return image

    def truth(self, ctx):
        out = {}
        if ctx.scene.render.spectral:
            out["channels"] = ["RGB"[i] if self.cfg.is_colour else "Y" for i in range(self.n_channels)]
            out["radiance_unit"] = (
                "detected-photon radiance per sensor colour, e⁻·s⁻¹·m⁻²·sr⁻¹ (specfilm with QE·T·λ/(hc))"
            )
        out["sensor"] = {
            **self.cfg.to_truth(),
            "frame": self.stats,
            "raw_encoding": "value = DN (no scaling); CFA pattern at pixel (0,0) as sensor.cfa",
        }
        return out
