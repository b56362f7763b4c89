"""Sweep files: a base scene, fixed overrides and axes over any scene key → a list of frames.

A sweep file (TOML)::

    scene = "../scenes/checkerboard.toml"   # relative to the sweep file
    name = "frame_{index:04d}"              # template: {index} and the axis keys
    seeds = "per-frame"                     # render.seed = base seed + index ("fixed": all the same)

    [set]                                   # overrides applied to every frame
    "render.spp" = 16

    [[axes]]                                # cartesian product of the listed keys
    kind = "grid"
    [axes.values]
    "camera.f_number" = [2.8, 5.6]
    "camera.focus_distance_m" = [0.5, 1.0, 2.0]

    [[axes]]                                # paired lists (all the same length)
    kind = "zip"
    [axes.values]
    "camera.position" = [[0, 0, -1], [0.1, 0, -1]]
    "camera.look_at" = [[0, 0, 0], [0.1, 0, 0]]

    [[axes]]                                # seeded random draws
    kind = "random"
    count = 20
    seed = 7
    [axes.values]
    "camera.position" = { dist = "uniform", low = [-0.1, 0, -0.8], high = [0.1, 0.1, -0.6] }
    "lens.distortion.k1" = { dist = "normal", mean = 0.0, std = 0.05 }
    "render.spp" = { dist = "choice", values = [4, 16] }

Several ``[[axes]]`` blocks combine as a cartesian product, the first block varying slowest.
Keys are the dotted keys of ``lenssim render --set``; values are typed TOML values and go
through the same schema checks. A value that names a file (``camera.lens_file``, a texture's
``file``, ``base``) is resolved as the scene file's own value would be: relative to the scene
file's folder, not the sweep file's or the working directory (``"camera.lens_file" =
["../lenses/dgauss50.toml", "../lenses/cooke-triplet.toml"]`` for a scene in ``scenes/``).
Sweeping ``camera.lens_file``, ``camera.f_number`` or ``camera.focus_distance_m`` changes the
camera only: the frames render on one loaded scene (a new lens compiles its ray kernel once).
Frame names may use ``{index}`` and any axis key, written as
the key (``{camera.f_number:.1f}``) or with underscores (``{camera_f_number}``); a name must
be a plain file stem (:mod:`lenssim.base.names`: ASCII letters, digits and ``._-``, not starting with
``.``, at most 128 characters): no ``/``, no ``..``, no absolute path.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import string
from pathlib import Path
from typing import Any

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError, MissingKeyError, TypeMismatchError
from lenssim.base.names import file_stem_problem
from lenssim.base.schema import (
    REQUIRED,
    SCHEMA_DIALECT,
    Field,
    Variants,
    check_table,
    check_value,
    table_schema,
    variants_schema,
)
from lenssim.scene.set_table import flatten_set

RESERVED_NAMES = {"manifest", "batch"}
#: The most frames a sweep expands to: a larger random count or grid is refused before anything is
#: drawn or listed (a count of 1e12 tried to allocate terabytes; a product of grids grows as fast).
MAX_FRAMES = 1_000_000

_LIST = {"type": "array", "minItems": 1}
_NUMBERS = {"anyOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}}]}
#: What a random axis draws a key's values from: { dist = ..., and the distribution's keys }.
DIST_FIELDS = {
    "uniform": {
        "low": Field("any", REQUIRED, "lower bound: a number or a list (per component)", schema=_NUMBERS),
        "high": Field("any", REQUIRED, "upper bound, >= low (same shape)", schema=_NUMBERS),
    },
    "normal": {
        "mean": Field("any", REQUIRED, "mean: a number or a list", schema=_NUMBERS),
        "std": Field("any", REQUIRED, "standard deviation, >= 0 (same shape)", schema=_NUMBERS),
    },
    "choice": {"values": Field("any", REQUIRED, "the values drawn from, uniformly", schema=_LIST)},
}
_DIST = Variants("dist", DIST_FIELDS, doc="uniform, normal or choice")
DISTRIBUTIONS = tuple(DIST_FIELDS)


def _values_field(doc: str, value_schema: dict) -> Field:
    return Field(
        "table", REQUIRED, doc, schema={"type": "object", "minProperties": 1, "additionalProperties": value_schema}
    )


#: The keys of each kind of ``[[axes]]`` block.
AXIS_FIELDS = {
    "grid": {"values": _values_field("dotted scene key → a non-empty list of values; the cartesian product", _LIST)},
    "zip": {"values": _values_field("dotted scene key → a list of values; all lists the same length, paired", _LIST)},
    "random": {
        "count": Field("int", REQUIRED, f"frames drawn (a sweep makes at most {MAX_FRAMES})", min=1, strict=True),
        "seed": Field("int", REQUIRED, "seed of the draws", min=0, strict=True),
        "values": _values_field(
            'dotted scene key → { dist = "uniform", low, high } | { dist = '
            '"normal", mean, std } | { dist = "choice", values }',
            variants_schema(_DIST, None),
        ),
    },
}
AXES = Variants("kind", AXIS_FIELDS, doc="grid (cartesian), zip (paired lists) or random (seeded draws)")
AXIS_KINDS = tuple(AXIS_FIELDS)
#: The top-level keys of a sweep file.
SWEEP_FIELDS = {
    "scene": Field("str", REQUIRED, "the base scene file, relative to the sweep file"),
    "name": Field(
        "str",
        "frame_{index:05d}",
        "frame-name template: {index} and the axis keys "
        "({camera.f_number:.1f} or {camera_f_number}); a plain file stem",
    ),
    "seeds": Field(
        "str",
        "per-frame",
        "per-frame: render.seed = the scene's seed + index; fixed: all the same",
        choices=("per-frame", "fixed"),
    ),
    "set": Field("table", {}, "dotted scene keys (the --set keys) fixed for every frame"),
    "axes": Field(
        "table_list", [], "[[axes]] blocks, combined as a cartesian product, the first varying slowest", variants=AXES
    ),
    "description": Field("str", "", "free text"),
}
TOP_KEYS = set(SWEEP_FIELDS)


def sweep_json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a sweep file (``lenssim schema --sweep``)."""
    return {
        "$schema": SCHEMA_DIALECT,
        "title": "lenssim sweep file",
        "description": "A lenssim sweep (TOML): a base scene, fixed keys and axes over any scene key",
        **table_schema(SWEEP_FIELDS),
    }


@dataclasses.dataclass(frozen=True)
class Frame:
    """One frame of a sweep: its index, file base name and the overrides that make it.

    ``params`` maps dotted scene keys to typed values (the axes' values plus the per-frame
    seed); ``fixed`` ([set]) is shared by all frames and is not repeated here.
    """

    index: int
    name: str
    params: dict


@dataclasses.dataclass
class Sweep:
    source: str
    scene_path: Path
    name_template: str
    seeds: str
    fixed: dict
    axes: list[dict]
    frames: list[Frame]
    sha256: str
    set_from_cli: tuple = ()  # the keys of ``fixed`` given on the command line (batch --set)

    def overrides(self, frame: Frame) -> dict:
        """All overrides of ``frame`` in application order: [set] first, then the frame's."""
        out = dict(self.fixed)
        out.update(frame.params)
        return out


def _plain(value: Any) -> Any:
    """numpy scalars/arrays → Python values (JSON and TOML friendly)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# -- axes -------------------------------------------------------------------------------------
def _err(source, key, msg):
    return ConfigError(source, key, msg)


def _check_frame_count(source: str, key: str, n: int) -> None:
    if n > MAX_FRAMES:
        raise _err(source, key, f"makes {n} frames; a sweep has at most {MAX_FRAMES} (split it into several)")


def _axis_points(source: str, i: int, axis: Any) -> tuple[list[str], list[dict]]:
    where = f"axes.{i}"
    if not isinstance(axis, dict):
        raise TypeMismatchError(source, where, "each [[axes]] entry must be a table")
    kind = _discriminator(source, f"{where}.kind", axis, AXES)
    axis = check_table(source, f"{where}.", axis, AXES.fields_for(kind))  # the kind's keys (AXIS_FIELDS)
    values = axis["values"]
    if not values:
        raise _err(
            source,
            f"{where}.values",
            'needs a table of dotted scene keys, e.g. [axes.values] "camera.f_number" = [2.8, 4.0]',
        )
    keys = list(values)
    if kind == "grid":
        lists = []
        for k in keys:
            v = values[k]
            if not isinstance(v, list) or not v:
                raise _err(source, f"{where}.values.{k}", "a grid axis needs a non-empty list of values")
            lists.append(v)
        _check_frame_count(source, f"{where}.values", math.prod(len(v) for v in lists))
        return keys, [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*lists)]
    if kind == "zip":
        n = None
        for k in keys:
            v = values[k]
            if not isinstance(v, list) or not v:
                raise _err(source, f"{where}.values.{k}", "a zip axis needs a non-empty list of values")
            if n is not None and len(v) != n:
                raise _err(
                    source,
                    f"{where}.values.{k}",
                    f"has {len(v)} values but {keys[0]} has {n}; zip lists must have the same length",
                )
            n = len(v)
        assert n is not None  # keys is not empty (values checked above)
        return keys, [{k: values[k][j] for k in keys} for j in range(n)]
    # random
    count, seed = axis["count"], axis["seed"]
    _check_frame_count(source, f"{where}.count", count)
    import numpy as np

    rng = np.random.Generator(np.random.PCG64(seed))
    draws = {}
    for k in keys:
        spec = values[k]
        kw = f"{where}.values.{k}"
        if not isinstance(spec, dict):
            raise _err(
                source,
                kw,
                'a random axis value is a table: { dist = "uniform", low = .., high = .. }, '
                '{ dist = "normal", mean = .., std = .. } or { dist = "choice", values = [..] }',
            )
        dist = _discriminator(source, f"{kw}.dist", spec, _DIST)
        check_table(source, f"{kw}.", spec, _DIST.fields_for(dist))  # the distribution's keys (DIST_FIELDS)
        need = tuple(DIST_FIELDS[dist])
        if dist == "choice":
            opts = spec["values"]
            if not isinstance(opts, list) or not opts:
                raise _err(source, f"{kw}.values", "needs a non-empty list")
            idx = rng.integers(0, len(opts), size=count)
            draws[k] = [opts[int(j)] for j in idx]
            continue
        a, b = (spec[need[0]], spec[need[1]])
        try:
            a_arr = np.asarray(a, dtype=np.float64)
            b_arr = np.asarray(b, dtype=np.float64)
        except (TypeError, ValueError):
            raise _err(source, kw, f"{need[0]} and {need[1]} must be numbers or lists of numbers") from None
        if a_arr.shape != b_arr.shape or a_arr.ndim > 1:
            raise _err(source, kw, f"{need[0]} and {need[1]} must have the same shape (a number or a list)")
        if not (np.all(np.isfinite(a_arr)) and np.all(np.isfinite(b_arr))):
            raise _err(source, kw, "bounds must be finite")
        if dist == "uniform":
            if np.any(b_arr < a_arr):
                raise _err(source, f"{kw}.high", "must be >= low")
            x = rng.uniform(a_arr, b_arr, size=(count,) + a_arr.shape)
        else:
            if np.any(b_arr < 0):
                raise _err(source, f"{kw}.std", "must be >= 0")
            x = rng.normal(a_arr, b_arr, size=(count,) + a_arr.shape)
        draws[k] = [_plain(row) for row in x]
    return keys, [{k: draws[k][j] for k in keys} for j in range(count)]


def _discriminator(source: str, key: str, table: dict, variants: Variants) -> str:
    """The value of ``table``'s discriminator (an axis's ``kind``, a draw's ``dist``), checked."""
    name = key.rsplit(".", 1)[-1]
    if name not in table:
        raise MissingKeyError(source, key, f"is required: {variants.doc}")
    return check_value(source, key, table[name], variants.all_fields()[name])


# -- names ------------------------------------------------------------------------------------
class _Formatter(string.Formatter):
    """``{camera.f_number}`` looks the whole dotted key up (no attribute access)."""

    def get_field(self, field_name, args, kwargs):
        if field_name in kwargs:
            return kwargs[field_name], field_name
        if field_name.replace(".", "_") in kwargs:
            return kwargs[field_name.replace(".", "_")], field_name
        raise KeyError(field_name)

    def format_field(self, value, format_spec):
        if isinstance(value, list) and not format_spec:
            return "_".join(self.format_field(v, "") for v in value)
        if isinstance(value, list):
            return "_".join(format(v, format_spec) for v in value)
        return format(value, format_spec)


def check_name(source: str, name: str, index: int) -> str:
    """Refuse a frame name that is not a plain file stem (:mod:`lenssim.base.names`: it could leave
    the output folder or be an odd file name) or that the batch's own files use."""
    where = "name"
    problem = file_stem_problem(name)
    if problem:
        raise _err(source, where, f"frame {index}: {problem}")
    if name.lower() in RESERVED_NAMES:
        raise _err(source, where, f"frame {index}: {name!r} is reserved for the batch's own files")
    return name


def frame_name(source: str, template: str, index: int, params: dict) -> str:
    fields = {"index": index}
    for k, v in params.items():
        fields[k] = v
        fields[k.replace(".", "_")] = v
    try:
        name = _Formatter().format(template, **fields)
    except KeyError as exc:
        avail = ", ".join(["index"] + [k for k in params])
        raise _err(source, "name", f"template field {{{exc.args[0]}}} is not known; available: {avail}") from None
    except (ValueError, TypeError, IndexError) as exc:
        raise _err(source, "name", f"bad template {template!r}: {exc}") from None
    return check_name(source, name, index)


# -- the sweep --------------------------------------------------------------------------------
def load(path: str | os.PathLike, overrides: dict | None = None) -> Sweep:
    """Read and expand a sweep file; raises :class:`ConfigError` (exit 2) on bad input.

    ``overrides`` (dotted scene key → value, e.g. from ``lenssim batch --set``) are added to
    the file's ``[set]``, replacing its entries; a key an axis varies is refused. They are
    part of the sweep's SHA-256, so ``--resume`` with other overrides is refused too.
    """
    path = Path(path)
    source = str(path)
    raw = inputfile.read_toml(path)
    digest = hashlib.sha256(path.read_bytes())
    if overrides:
        fixed = raw.get("set", {})
        if isinstance(fixed, dict):  # else from_dict reports the malformed [set]
            raw = {**raw, "set": {**flatten_set(fixed), **overrides}}
        digest.update(json.dumps(overrides, sort_keys=True, default=str).encode())
    sweep = from_dict(raw, source=source, base_dir=path.resolve().parent, sha256=digest.hexdigest())
    sweep.set_from_cli = tuple(overrides or {})
    varied = {k for f in sweep.frames for k in f.params}  # the axes' keys (per-frame seeds come later)
    for key in overrides or {}:
        if key in varied:
            raise ConfigError(
                "--set", key, f"is varied by the sweep's axes in {source}; --set can only fix keys the axes leave alone"
            )
    return sweep


def from_dict(raw: dict, source: str = "<sweep>", base_dir: str | os.PathLike = ".", sha256: str = "") -> Sweep:
    # each [[axes]] block is checked by _axis_points, which names it axes.<i>
    top = check_table(source, "", raw, {**SWEEP_FIELDS, "axes": Field("any", [])})
    scene = top["scene"]
    if not scene:
        raise _err(source, "scene", "names the base scene file (relative to the sweep file)")
    scene_path = Path(scene)
    if not scene_path.is_absolute():
        scene_path = Path(base_dir) / scene_path
    scene_path = Path(os.path.normpath(scene_path))
    if not inputfile.is_file(scene_path):
        raise _err(source, "scene", f"{scene_path}: file not found")
    template, seeds = top["name"], top["seeds"]
    fixed = flatten_set(top["set"])
    axes = top["axes"]
    if isinstance(axes, dict):
        axes = [axes]
    if not isinstance(axes, list):
        raise TypeMismatchError(source, "axes", "must be an array of tables ([[axes]])")
    blocks = []
    seen_keys: dict[str, int] = {}
    for i, axis in enumerate(axes):
        keys, points = _axis_points(source, i, axis)
        for k in keys:
            if k in seen_keys:
                raise _err(source, f"axes.{i}.values.{k}", f"is already varied by axes.{seen_keys[k]}")
            seen_keys[k] = i
        blocks.append(points)
    _check_frame_count(source, "axes", math.prod(len(b) for b in blocks))
    combos = itertools.product(*blocks) if blocks else [()]
    frames = []
    names: dict[str, int] = {}
    for index, combo in enumerate(combos):
        params: dict = {}
        for point in combo:
            params.update({k: _plain(v) for k, v in point.items()})
        name = frame_name(source, template, index, params)
        if name in names:
            raise _err(
                source,
                "name",
                f"frames {names[name]} and {index} are both named {name!r}; "
                "use {index} or more axis keys in the template",
            )
        names[name] = index
        frames.append(Frame(index=index, name=name, params=params))
    return Sweep(
        source=source,
        scene_path=scene_path,
        name_template=template,
        seeds=seeds,
        fixed=fixed,
        axes=list(axes),
        frames=frames,
        sha256=sha256,
    )
