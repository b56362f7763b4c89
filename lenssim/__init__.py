"""lenssim: a physically based pinhole / thin-lens camera simulator on Mitsuba 3.

Importing lenssim imports neither drjit nor mitsuba; the engine is configured at the entry
points (:func:`render`, the CLI). Public API::

    scene = lenssim.load("scenes/checkerboard.toml", overrides=["camera.f_number=4"])
    result = lenssim.render(scene, spp=64)      # the frame `lenssim render` writes: image, truth, …
    uv = lenssim.project(points_world, result.truth)
"""

from __future__ import annotations

from lenssim._version import __version__

__all__ = ["load", "render", "project", "__version__"]


def load(path, overrides=None):
    """Load and validate a scene file (TOML); see :func:`lenssim.scene.loader.load`."""
    from lenssim.scene.loader import load as _load

    return _load(path, overrides=overrides)


def render(scene, spp=None, seed=None, variant=None, camera=None, depth=None, stages="all", renderer=None):
    """The frame ``lenssim render`` writes, in memory: see :func:`lenssim.frame.pipeline.render`
    (``stages="none"``: the radiance before the lens and sensor stages; ``renderer``: a
    :class:`lenssim.rendering.renderer.Renderer` whose loaded scene many frames reuse)."""
    from lenssim.frame.pipeline import render as _render

    return _render(
        scene, spp=spp, seed=seed, variant=variant, camera=camera, depth=depth, stages=stages, renderer=renderer
    )


def project(points_world, truth, channel=None, detail=False):
    """Pixel positions (OpenCV convention) of world points; see :func:`lenssim.frame.projection.project_truth`
    (``detail=True``: per channel the chief ray's hit and the spot's centroid)."""
    from lenssim.frame.projection import project_truth

    return project_truth(points_world, truth, channel=channel, detail=detail)
