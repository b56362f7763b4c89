"""Lens effects: distortion, chromatic aberration, vignetting, and the one resampling warp.

Physics modules (distortion, chromatic, vignetting) are pure; each formula is written once on
array-like values and an array namespace ``xp`` (:mod:`lenssim.lens.xp`: numpy float64 for the
truth, Dr.Jit for the warp and ray kernels). :mod:`lenssim.lens.warp` imports drjit lazily,
inside its functions. :mod:`lenssim.lens.stages` turns a scene's [lens] into frame stages
(:mod:`lenssim.base.stage`).

Main entry points::

    from lenssim.lens.config import lens_from_dict, LensConfig
    from lenssim.lens.warp import overscan, apply_lens, project_points, unproject_pixels
"""

from lenssim.lens import config, warp

__all__ = ["lens_from_dict", "LensConfig", "overscan", "apply_lens", "project_points", "unproject_pixels"]


def __getattr__(name):
    if name in ("lens_from_dict", "LensConfig"):
        return getattr(config, name)
    if name in ("overscan", "apply_lens", "project_points", "unproject_pixels"):
        return getattr(warp, name)
    raise AttributeError(name)
