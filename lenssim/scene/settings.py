"""The scene's ``[render]`` and ``[truth]`` settings, validated (SI units)."""

from __future__ import annotations

import dataclasses

import numpy as np

from lenssim.base.errors import ConfigError
from lenssim.base.exr import DEFAULT_ZIP_LEVEL
from lenssim.base.schema import Field, check_table, check_value
from lenssim.scene.keys import (
    TRUTH_FIELDS,
)


@dataclasses.dataclass
class RenderSettings:
    spp: int
    sub_frames: int
    seed: int
    variant: str
    integrator: str
    max_depth: int
    sampler: str
    depth_map: bool
    spectral: bool
    outputs: tuple
    exr_compression: str
    exr_zip_level: int = DEFAULT_ZIP_LEVEL


@dataclasses.dataclass(frozen=True)
class TruthSettings:
    """``[truth]``: world directions (unit vectors) for vanishing points; the ground normal (unit)."""

    directions: tuple
    ground_normal: tuple


def check_truth(source, table: dict) -> TruthSettings:
    t = check_table(source, "truth.", table, TRUTH_FIELDS)
    dirs = t["directions"]
    if not isinstance(dirs, list):
        raise ConfigError(source, "truth.directions", f"must be a list of [x, y, z] directions, got {dirs!r}")
    if len(dirs) > 1000:
        raise ConfigError(source, "truth.directions", f"at most 1000 directions (got {len(dirs)})")
    keyed = [
        (f"truth.directions[{i}]", check_value(source, f"truth.directions[{i}]", d, Field("vec3")))
        for i, d in enumerate(dirs)
    ] + [("truth.ground_normal", t["ground_normal"])]
    unit = []
    for key, d in keyed:
        largest = max(abs(x) for x in d)
        if largest == 0.0:
            raise ConfigError(source, key, f"must be a non-zero direction (got {d!r})")
        v = np.asarray(d, np.float64) / largest  # scaled first: the norm of [1e308, ...] would overflow
        unit.append(tuple(float(x) for x in v / np.linalg.norm(v)))
    return TruthSettings(directions=tuple(unit[:-1]), ground_normal=unit[-1])
