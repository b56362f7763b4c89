"""The ``[calib]`` table of a calibration file and the flags of ``lenssim calib make``, validated
together before anything is written.

Every key has a :class:`~lenssim.base.schema.Field` (kind, default, range, unit); an error names the
file and the dotted key (``calib.target.cols``) when the value is the file's, or the flag
(``--pattern-size``) when a flag gave it. Flags override the file. Checks that involve two values
(``black < white``, near <= far, a ChArUco board's markers) name the one the user gave last.

==================================  ==========================================================
``[calib]``                         views (1..100000, 20), seed (>= 0, 0), exr (bool, true)
``[calib.target]``                  see :data:`TARGET_FIELDS` (``--target``, ``--pattern-size``,
                                    ``--square-mm``, ``--bend-mm``, ``--wave-mm``)
``[calib.poses]``                   see :data:`POSE_FIELDS` (``--max-tilt-deg``, ``--distance-m``,
                                    ``--margin-px``, ``--partial``)
``[[calib.rig]]``                   name, position_m, rotation_deg, set (scene keys)
``[calib.motion]``                  hand-held views: see :data:`lenssim.motion.handheld.MOTION_FIELDS`
==================================  ==========================================================
"""

from __future__ import annotations

import dataclasses

from lenssim.base.errors import ConfigError
from lenssim.base.schema import Field as F
from lenssim.base.schema import LowerBound, check_table, check_value, suggest
from lenssim.motion.handheld import handheld_options
from lenssim.scene.set_table import flatten_set

KINDS = ("checkerboard", "circles", "acircles", "charuco")
POS = LowerBound(min=0.0, min_exclusive=True)
MAX_MM = 1e6  # 1 km: a bound on board lengths that keeps the board mesh and its texture finite

CALIB_FIELDS = {
    "views": F("int", 20, "views per camera", min=1, max=100000),
    "seed": F("int", 0, "pose-sampling seed", min=0, max=2**63 - 1),
    "exr": F("bool", True, "keep the linear EXR of every view"),
    "target": F("table", {}, "the board"),
    "poses": F("table", {}, "how views are drawn"),
    "rig": F("any", [], "extra cameras: [[calib.rig]] tables"),
    "motion": F("table", {}, "hand-held views along one trajectory, with a Kalibr-like export"),
}
TARGET_FIELDS = {
    "type": F("str", "checkerboard", choices=KINDS),
    "cols": F("int", 9, "inner corners / circles / charuco squares across", min=2, max=1000),
    "rows": F("int", 6, "inner corners / circles / charuco squares down", min=2, max=1000),
    "square_mm": F("float", 30.0, "square size / circle spacing", "mm", **POS, max=MAX_MM),
    "border": F("int", 1, "white margin, in squares", min=1, max=100),
    "dictionary": F("str", "DICT_4X4_50", "charuco: an OpenCV ArUco dictionary name"),
    "bits_per_square": F("int", 8, "charuco: texels per square", min=1, max=64),
    "radius_mm": F("float", None, "circle radius (default a quarter of the spacing)", "mm", **POS, max=MAX_MM),
    "black": F("float", 0.04, "printed black reflectance", min=0.0, max=1.0),
    "white": F("float", 0.85, "paper reflectance", min=0.0, max=1.0),
    "bend_mm": F("float", 0.0, "parabolic bow amplitude", "mm", min=-MAX_MM, max=MAX_MM),
    "wave_mm": F("float", 0.0, "waviness amplitude", "mm", min=-MAX_MM, max=MAX_MM),
    "wave_period_mm": F("float", 100.0, "waviness period", "mm", **POS, max=MAX_MM),
    "subdiv": F("int", 4, "non-flat boards: mesh quads per square side", min=1, max=64),
}
POSE_FIELDS = {
    "max_tilt_deg": F("float", 45.0, "tilt bound about both board axes", "deg", min=0.0, max=80.0),
    "max_roll_deg": F("float", 20.0, "in-plane rotation bound", "deg", min=0.0, max=180.0),
    "distance_m": F(
        "vec2", None, "[near, far] camera–board distance (default from the board's size)", "m", **POS, max=1e12
    ),
    "margin_px": F("float", 20.0, "free pixels around the target", "px", min=0.0, max=1e5),
    "partial_fraction": F("float", 0.0, "share of views with the target partly outside", min=0.0, max=1.0),
    "coverage_cells": F("ivec2", [8, 6], "[nx, ny] cells of the coverage map", min=1, max=1000),
}
RIG_FIELDS = {
    "name": F("str", None, "a label"),
    "position_m": F("vec3", [0.0, 0.0, 0.0], "centre in camera 0's frame", "m", min=-1e12, max=1e12),
    "rotation_deg": F(
        "vec3", [0.0, 0.0, 0.0], "x-y-z Euler angles, camera 0 → this camera", "deg", min=-3600.0, max=3600.0
    ),
    "set": F("table", {}, 'scene keys for this camera, e.g. { "camera.fx_px" = 1000.0 }'),
}

#: The flag that gives each value, by (section, key); section "" is [calib] itself.
FLAGS = {
    ("", "views"): "--views",
    ("", "seed"): "--seed",
    ("", "exr"): "--no-exr",
    ("target", "type"): "--target",
    ("target", "cols"): "--pattern-size",
    ("target", "rows"): "--pattern-size",
    ("target", "square_mm"): "--square-mm",
    ("target", "bend_mm"): "--bend-mm",
    ("target", "wave_mm"): "--wave-mm",
    ("poses", "max_tilt_deg"): "--max-tilt-deg",
    ("poses", "distance_m"): "--distance-m",
    ("poses", "margin_px"): "--margin-px",
    ("poses", "partial_fraction"): "--partial",
}
_SECTION_FIELDS = {"": CALIB_FIELDS, "target": TARGET_FIELDS, "poses": POSE_FIELDS}


@dataclasses.dataclass(frozen=True)
class CalibSettings:
    """The validated [calib] table with the flags applied (file units: mm, degrees)."""

    views: int
    seed: int
    exr: bool
    target: dict
    poses: dict
    rig: list[dict]
    #: [calib.motion] (:class:`lenssim.motion.handheld.HandheldOptions`), None when not hand-held
    motion: object = None


class _Where:
    """Which file key or flag a value came from, for messages."""

    def __init__(self, source: str, flags: dict):
        self.source, self.flags = source, flags

    def __call__(self, section: str, key: str) -> tuple[str | None, str]:
        if (section, key) in self.flags:
            return None, FLAGS[(section, key)]
        return self.source, ".".join(p for p in ("calib", section, key) if p)

    def error(self, section: str, key: str, message: str) -> ConfigError:
        return ConfigError(*self(section, key), message)


def calib_settings(source: str, calib: dict, flags: dict | None = None) -> CalibSettings:
    """Validate the ``[calib]`` table of ``source`` and the flag values ``flags``
    ({(section, key): value}, see :data:`FLAGS`; None values are left out) together.

    Raises :class:`ConfigError` naming ``source`` and ``calib.<section>.<key>``, or the flag."""
    flags = {k: v for k, v in (flags or {}).items() if v is not None}
    for k in flags:
        if k not in FLAGS:
            raise ValueError(f"no flag for calib key {k}")
    if calib is None:
        calib = {}
    top = check_table(source, "calib.", calib, CALIB_FIELDS)
    sections = {"": top}
    for name in ("target", "poses"):
        sections[name] = check_table(source, f"calib.{name}.", top[name], _SECTION_FIELDS[name])
    for (section, key), value in flags.items():
        sections[section][key] = check_value(None, FLAGS[(section, key)], value, _SECTION_FIELDS[section][key])
    where = _Where(source, flags)
    target, poses = sections["target"], sections["poses"]
    _check_target(target, where)
    near_far = poses["distance_m"]
    if near_far is not None and not near_far[0] <= near_far[1]:
        raise where.error("poses", "distance_m", f"needs near <= far (got {near_far})")

    return CalibSettings(
        views=top["views"],
        seed=top["seed"],
        exr=top["exr"],
        target=target,
        poses=poses,
        rig=_rig_tables(source, top["rig"]),
        motion=handheld_options(source, top["motion"]),
    )


def _check_target(t: dict, where: _Where) -> None:
    if t["type"] == "charuco" and min(t["cols"], t["rows"]) < 3:
        raise where.error("target", "cols", f"a charuco board needs at least 3×3 squares (got {t['cols']}×{t['rows']})")
    if not t["black"] < t["white"]:
        raise where.error("target", "black", f"must be below white ({t['black']:g} >= {t['white']:g})")
    if t["radius_mm"] is not None:
        spacing = t["square_mm"] * (2**0.5 if t["type"] == "acircles" else 1.0)
        if not t["radius_mm"] < 0.5 * spacing:
            raise where.error(
                "target",
                "radius_mm",
                f"must be less than half the circle spacing ({0.5 * spacing:g} mm; got {t['radius_mm']:g})",
            )
    if t["type"] == "charuco":
        _check_charuco(t, where)


def _check_charuco(t: dict, where: _Where) -> None:
    """The dictionary exists, holds a marker for every white square, and a marker (its bits plus
    a one-bit border) fits inside a square of ``bits_per_square`` texels."""
    try:
        import cv2
    except ImportError:  # pragma: no cover
        raise where.error("target", "type", "charuco targets need OpenCV: pip install opencv-python-headless") from None
    names = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
    if t["dictionary"] not in names:
        raise where.error(
            "target",
            "dictionary",
            f"unknown ArUco dictionary {t['dictionary']!r}"
            f"{suggest(t['dictionary'], names)}; e.g. DICT_4X4_50, DICT_5X5_100",
        )
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, t["dictionary"]))
    markers = t["cols"] * t["rows"] // 2
    if markers > d.bytesList.shape[0]:
        raise where.error(
            "target",
            "cols",
            f"a {t['cols']}×{t['rows']} charuco board needs {markers} markers; "
            f"{t['dictionary']} has {d.bytesList.shape[0]} "
            f"(choose a larger dictionary)",
        )
    if not d.markerSize + 2 < t["bits_per_square"]:
        raise where.error(
            "target",
            "bits_per_square",
            f"must exceed the marker's {d.markerSize + 2} bits "
            f"({t['dictionary']}: {d.markerSize} + a 1-bit border; got "
            f"{t['bits_per_square']})",
        )


def _rig_tables(source: str, rig) -> list[dict]:
    """Each ``[[calib.rig]]`` table checked against :data:`RIG_FIELDS`; ``set`` flattened to dotted keys."""

    if isinstance(rig, dict):
        rig = [rig]
    if not isinstance(rig, list) or not all(isinstance(t, dict) for t in rig):
        raise ConfigError(source, "calib.rig", f"must be an array of tables ([[calib.rig]]), got {rig!r}")
    out = []
    for i, tab in enumerate(rig):
        checked = check_table(source, f"calib.rig[{i}].", tab, RIG_FIELDS)
        checked["set"] = flatten_set(checked["set"])
        out.append({k: v for k, v in checked.items() if k in tab or k == "set"})
    return out
