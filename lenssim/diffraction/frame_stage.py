"""The ``diffraction`` entry of the frame-stage registry (:mod:`lenssim.frame.stage_registry`): the
stage of the scene's ``[lens.diffraction]`` model — "airy" (:mod:`lenssim.diffraction.stage`),
"fresnel" (:mod:`lenssim.diffraction.fresnel_stage`), "pupil" (:mod:`lenssim.diffraction.pupil_stage`).
It sits above the three, which share only the pieces of :mod:`lenssim.diffraction.stage`."""

from __future__ import annotations

from lenssim.base.errors import ConfigError
from lenssim.base.stage import Stage
from lenssim.diffraction import fresnel_stage, pupil_stage
from lenssim.diffraction.stage import KEY, build_airy

#: model -> builder(scene, cfg) -> the stage (its checks raise ConfigError naming the key).
BUILDERS = {"airy": build_airy, "fresnel": fresnel_stage.build, "pupil": pupil_stage.build}


class Diffraction(Stage):
    """Chooses the stage; it is never itself a frame's stage."""

    name = "diffraction"
    timing_key = "diffraction"

    @classmethod
    def from_scene(cls, scene):
        """The stage of ``scene``'s ``[lens.diffraction]`` model, or None without one."""
        cfg = getattr(scene, "diffraction", None)
        if cfg is None or cfg.is_identity:
            return None
        builder = BUILDERS.get(cfg.model)
        if builder is None:
            raise ConfigError(
                scene.source, f"{KEY}.model", f"model {cfg.model!r} has no stage here (allowed: {', '.join(BUILDERS)})"
            )
        return builder(scene, cfg)
