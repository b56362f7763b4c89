"""lenssim: a physically based pinhole / thin-lens camera simulator on Mitsuba 3.

Importing lenssim imports neither drjit nor mitsuba; the engine is configured at the entry
points (:func:`render`, the CLI). Public API::

    scene = lenssim.load("scenes/checkerboard.toml", overrides=["camera.f_number=4"])
    result = lenssim.render(scene, spp=64)      # the frame `lenssim render` writes: image, truth, …
    uv = lenssim.project(points_world, result.truth)
    g = lenssim.grad(scene, ["camera.fx_px", "lens.distortion.k1"], target=image)   # loss, ∂loss/∂…
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal, overload

from lenssim._version import __version__

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import ArrayLike

    from lenssim.camera.model import Camera
    from lenssim.frame.corners import Corners
    from lenssim.frame.fit import FitResult
    from lenssim.frame.grad import GradResult
    from lenssim.frame.projection import ChannelPoints
    from lenssim.frame.result import FrameResult
    from lenssim.rendering.renderer import Renderer
    from lenssim.scene.loader import Scene

__all__ = ["load", "render", "project", "unproject", "grad", "fit", "__version__"]


def load(path: str | os.PathLike[str], overrides: Sequence[str] | None = None) -> Scene:
    """Load and validate a scene file (TOML); see :func:`lenssim.scene.loader.load`."""
    from lenssim.scene.loader import load as _load  # here, not at the top: `import lenssim` loads nothing else

    return _load(path, overrides=overrides)


def render(
    scene: Scene,
    spp: int | None = None,
    seed: int | None = None,
    variant: str | None = None,
    camera: Camera | None = None,
    depth: bool | None = None,
    stages: str | Sequence[str] = "all",
    renderer: Renderer | None = None,
    aovs: Sequence[str] | None = None,
) -> FrameResult:
    """The frame ``lenssim render`` writes, in memory: see :func:`lenssim.frame.pipeline.render`
    (``stages="none"``: the radiance before the lens and sensor stages; ``renderer``: a
    :class:`lenssim.rendering.renderer.Renderer` whose loaded scene many frames reuse; ``aovs``:
    per-pixel planes, e.g. ``["position", "normal", "instance"]``, as ``render.aovs``, returned as
    the result's ``aovs``)."""
    from lenssim.frame.pipeline import render as _render

    return _render(
        scene,
        spp=spp,
        seed=seed,
        variant=variant,
        camera=camera,
        depth=depth,
        stages=stages,
        renderer=renderer,
        aovs=aovs,
    )


def grad(scene: Scene, params: Sequence[str], target: np.ndarray, loss: Any = "l2") -> GradResult:
    """The loss of ``scene``'s frame (the lens stage's radiance; with a [sensor] its expected raw DN)
    against ``target`` and its gradient with respect to ``params``: the intrinsics, distortion,
    vignetting, pose, focus and sensor, by their scene keys (``camera.fx_px``,
    ``lens.distortion.k1``, ``sensor.gain_dn_per_e``, …); see :func:`lenssim.frame.grad.grad`."""
    from lenssim.frame.grad import grad as _grad

    return _grad(scene, params, target, loss)


def fit(
    scene: Scene,
    target: np.ndarray,
    params: Sequence[str],
    loss: str = "l2",
    iters: int | None = None,
    corners: Corners | None = None,
) -> FitResult:
    """The values of ``params`` (as :func:`grad` takes them) that make ``scene``'s frame match
    ``target``: Levenberg–Marquardt, coarse to fine, on the ``loss`` ("l2", "l1" or "ssim"), at most
    ``iters`` accepted steps per level, with the reprojection error of detected ``corners``
    (:class:`lenssim.frame.corners.Corners`) added; see :func:`lenssim.frame.fit.fit`."""
    from lenssim.frame.fit import STEPS_PER_LEVEL
    from lenssim.frame.fit import fit as _fit

    return _fit(scene, target, params, STEPS_PER_LEVEL if iters is None else iters, loss, corners)


@overload
def project(
    points_world: ArrayLike,
    truth: dict[str, Any] | Camera,
    channel: int | str | None = None,
    detail: Literal[False] = False,
) -> np.ndarray: ...
@overload
def project(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, *, detail: Literal[True]
) -> ChannelPoints: ...
@overload
def project(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints: ...
def project(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints:
    """Pixel positions (OpenCV convention) of world points; see :func:`lenssim.frame.projection.project_truth`
    (``detail=True``: per channel the chief ray's hit and the spot's centroid)."""
    from lenssim.frame.projection import project_truth

    return project_truth(points_world, truth, channel=channel, detail=detail)


def unproject(
    pixels: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, frame: str = "world"
) -> np.ndarray:
    """Unit ray directions (N, 3) of pixels (N, 2), the inverse of :func:`project` through the
    recorded lens model (NaN where a wide lens's pixel has no ray); see
    :func:`lenssim.frame.projection.unproject_truth` (``frame="camera"``: camera-frame rays)."""
    from lenssim.frame.projection import unproject_truth  # here, not at the top: `import lenssim` loads nothing else

    return unproject_truth(pixels, truth, channel=channel, frame=frame)
