"""A scene's objects, materials and lights, validated: each table's keys and values checked, its
files resolved (:mod:`lenssim.scene.files`), degenerate shapes refused.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np

from lenssim.base.errors import ConfigError
from lenssim.base.inputfile import resolve_file
from lenssim.base.schema import check_table, suggest
from lenssim.camera import frames
from lenssim.scene.files import MESH_SUFFIXES, check_spectrum, resolve_image
from lenssim.scene.keys import (
    EMITTER_FIELDS,
    LIGHT_FIELDS,
    MATERIAL_FIELDS,
    MAX_COORD_M,
    MIN_SIZE_M,
    OBJECT_FIELDS,
)


@functools.lru_cache(maxsize=1)
def conductor_names() -> tuple[str, ...]:
    """The conductor names Mitsuba has data for (``mitsuba/data/ior/<name>.eta.spd``) and ``"none"``
    (a perfect mirror); () when its data folder is not found (Mitsuba checks the name itself then)."""
    spec = importlib.util.find_spec("mitsuba")
    folders = list(spec.submodule_search_locations or []) if spec else []
    if spec is not None and spec.origin:
        # once imported, mitsuba is its alias extension module: no search locations, the same folder
        folders.append(str(Path(spec.origin).parent))
    for folder in folders:
        names = sorted(p.name[: -len(".eta.spd")] for p in (Path(folder) / "data" / "ior").glob("*.eta.spd"))
        if names:
            return (*names, "none")
    return ()


def check_material(source, key, table, base_dir) -> dict:
    table = dict(table)
    kind = table.pop("type", "diffuse")
    twosided = table.pop("twosided", None)
    if not isinstance(kind, str) or kind not in MATERIAL_FIELDS:
        raise ConfigError(
            source,
            f"{key}.type",
            f"must be one of {', '.join(map(repr, MATERIAL_FIELDS))}"
            f"{suggest(str(kind), MATERIAL_FIELDS)} (got {kind!r})",
        )
    if twosided is not None and not isinstance(twosided, bool):
        raise ConfigError(source, f"{key}.twosided", "must be true or false")
    out = check_table(source, f"{key}.", table, MATERIAL_FIELDS[kind])
    metals = conductor_names()
    if "material" in out and metals and out["material"] not in metals:
        raise ConfigError(
            source,
            f"{key}.material",
            f"unknown conductor{suggest(out['material'], metals)} "
            f"(got {out['material']!r}; Mitsuba's list: {', '.join(metals)})",
        )
    for k, field in MATERIAL_FIELDS[kind].items():
        if field.kind == "spectrum":
            out[k] = check_spectrum(source, f"{key}.{k}", out[k], base_dir)
    out["type"] = kind
    out["twosided"] = (
        bool(twosided)
        if twosided is not None
        else kind in ("diffuse", "plastic", "roughplastic", "conductor", "roughconductor")
    )
    return out


def _check_not_degenerate(source, key, o) -> None:
    """Refuse a shape with no extent: a scale component 0 (or below
    :data:`~lenssim.scene.keys.MIN_SIZE_M`, or above :data:`~lenssim.scene.keys.MAX_COORD_M`), a
    cylinder whose p0 equals p1, a sphere or cylinder whose radius times its scale is below
    :data:`~lenssim.scene.keys.MIN_SIZE_M` (Mitsuba warns and draws nothing, a mesh's normals
    cannot be transformed)."""
    scale = o["scale"]
    factors = [1.0, 1.0, 1.0] if scale is None else (scale if isinstance(scale, list) else [scale] * 3)
    for i, v in enumerate(factors):
        if not MIN_SIZE_M <= abs(v) <= MAX_COORD_M:
            where = f"{key}.scale" + (f"[{i}]" if isinstance(scale, list) else "")
            what = "0 flattens the shape" if v == 0 else f"{v!r} is out of range"
            raise ConfigError(
                source, where, f"{what} (allowed: {MIN_SIZE_M:g} <= |scale| <= {MAX_COORD_M:g}; negative mirrors)"
            )
    smallest = min(abs(v) for v in factors)
    if o["type"] in ("sphere", "cylinder"):
        radius = 1.0 if o["radius"] is None else o["radius"]
        if radius * smallest < MIN_SIZE_M:
            raise ConfigError(
                source,
                f"{key}.radius",
                f"radius × scale = {radius * smallest:g} m is below {MIN_SIZE_M:g} m: the shape is degenerate",
            )
    if o["type"] == "cylinder" and o["p0"] is not None:
        length = float(np.linalg.norm(np.subtract(o["p1"], o["p0"])))
        if length * smallest < MIN_SIZE_M:
            raise ConfigError(
                source,
                f"{key}.p1",
                f"is {length:g} m from p0 (scaled {length * smallest:g} m): the "
                f"cylinder has no length (at least {MIN_SIZE_M:g} m)",
            )


def check_object(source, index, table, base_dir) -> dict:
    key = f"objects[{index}]"
    o = check_table(source, f"{key}.", table, OBJECT_FIELDS)
    kind = o["type"]
    if kind == "mesh":
        if not o["file"]:
            raise ConfigError(source, f"{key}.file", "is required for a mesh")
        o["file"] = str(resolve_file(source, f"{key}.file", o["file"], base_dir, MESH_SUFFIXES))
    elif o["file"]:
        raise ConfigError(source, f"{key}.file", f"only applies to meshes (type is {kind!r})")
    if kind == "cylinder" and (o["p0"] is None) != (o["p1"] is None):
        raise ConfigError(source, f"{key}.p1", "p0 and p1 go together")
    if kind not in ("sphere", "cylinder") and (o["radius"] is not None or o["center"] is not None):
        raise ConfigError(
            source, f"{key}.radius", f"radius/center only apply to spheres and cylinders (type is {kind!r})"
        )
    _check_not_degenerate(source, key, o)
    o["material"] = check_material(source, f"{key}.material", o["material"], base_dir)
    if o["emitter"] is not None:
        em = check_table(source, f"{key}.emitter.", o["emitter"], EMITTER_FIELDS)
        if isinstance(em["radiance"], dict):
            raise ConfigError(source, f"{key}.emitter.radiance", "must be a number or [r, g, b]")
        o["emitter"] = em
    return o


ENVIRONMENT_LIGHTS = ("constant", "envmap")


def _check_one_environment(source, lights) -> None:
    """Mitsuba takes at most one environment emitter per scene (constant or envmap)."""
    envs = [i for i, light in enumerate(lights) if light["type"] in ENVIRONMENT_LIGHTS]
    if len(envs) > 1:
        raise ConfigError(
            source,
            f"lights[{envs[1]}].type",
            f"a second environment light (lights[{envs[0]}] is "
            f"{lights[envs[0]]['type']!r}): a scene takes at most "
            "one constant or envmap light",
        )


def check_light(source, index, table, base_dir) -> dict:
    key = f"lights[{index}]"
    table = dict(table)
    kind = table.pop("type", None)
    if not isinstance(kind, str) or kind not in LIGHT_FIELDS:
        raise ConfigError(source, f"{key}.type", f"must be one of {', '.join(map(repr, LIGHT_FIELDS))} (got {kind!r})")
    out = check_table(source, f"{key}.", table, LIGHT_FIELDS[kind])
    for k, field in LIGHT_FIELDS[kind].items():
        if field.kind == "spectrum" and isinstance(out[k], dict):
            raise ConfigError(source, f"{key}.{k}", "must be a number or [r, g, b]")
    if kind == "envmap":
        out["file"] = str(resolve_image(source, f"{key}.file", out["file"], base_dir))
    if kind == "directional" and not np.any(out["direction"]):
        raise ConfigError(source, f"{key}.direction", "must not be zero")
    if kind == "spot":
        try:
            frames.rotation_look_at(out["position"], out["look_at"], out["up"])
        except frames.LookAtError as exc:
            raise ConfigError(source, f"{key}.{exc.argument}", str(exc)) from None
    out["type"] = kind
    return out
