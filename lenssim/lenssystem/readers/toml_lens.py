"""lenssim's own lens format (TOML): a ``[lens]`` table and one ``[[surfaces]]`` table per surface,
object side first.

    [lens]
    name = "Double Gauss 50 mm f/2"          # optional (default: the file's stem)
    citation = "US 2,673,491; Smith, Modern Lens Design, 2nd ed., p. 312"
    units = "mm"                              # optional; lengths are millimetres

    [[surfaces]]
    radius_mm = 29.475                        # signed (> 0: centre of curvature on the sensor side), 0 = flat
    thickness_mm = 3.76                       # to the next surface (the last: to the sensor)
    medium = "N-BK7"                          # "air" (default), a glass name, { glass, catalog }, { n_d, V_d }
    semi_diameter_mm = 12.6                   # clear semi-diameter, > 0
    conic = 0.0                               # optional, k (0 sphere, −1 paraboloid)
    aspheric = [0.0, 1.2e-7]                  # optional, A4, A6, … A16 (A_2i in mm^(1−2i))
    stop = false                              # optional; exactly one surface is the stop

Errors name the key as ``surfaces[3].radius_mm`` (0-based, as the table is listed).
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError, MissingKeyError, RangeError, TypeMismatchError
from lenssim.base.schema import unknown_key_error
from lenssim.lenssystem.media import AIR, medium_from_spec
from lenssim.lenssystem.prescription import Prescription, Surface
from lenssim.lenssystem.readers._text import read_lens_text

TOP_KEYS = ("lens", "surfaces")
LENS_KEYS = ("name", "citation", "units")
SURFACE_KEYS = ("radius_mm", "thickness_mm", "medium", "semi_diameter_mm", "conic", "aspheric", "stop")
REQUIRED_SURFACE_KEYS = ("radius_mm", "thickness_mm", "semi_diameter_mm")
MAX_ASPHERIC_TERMS = 7  # A4 … A16


def read_toml_lens(path: str | os.PathLike, source: str | None = None) -> Prescription:
    """The prescription in the lenssim TOML file ``path`` (``source``: the file as the user named
    it, for messages; default ``str(path)``). Not yet validated (:func:`..validate.validate`)."""
    source = str(path) if source is None else source
    text = read_lens_text(path, source)
    try:
        raw = tomllib.loads(text)
    except RecursionError:
        raise ConfigError(source, None, f"malformed TOML: {inputfile.NESTED_TOO_DEEPLY}") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        line, col = getattr(exc, "lineno", None), getattr(exc, "colno", None)
        if line is None:  # Python < 3.14 puts the place into the message only
            import re

            found = re.search(r"\(at line (\d+), column (\d+)\)", msg)
            if found:
                line, col = int(found.group(1)), int(found.group(2))
        msg = msg.split(" (at line")[0]
        where = f"{source}:{line}:{col}" if line else source
        raise ConfigError(where, None, f"malformed TOML: {msg}") from None
    return lens_from_dict(raw, source, default_name=Path(path).stem)


def lens_from_dict(raw: dict, source: str, default_name: str = "lens") -> Prescription:
    """The prescription in ``raw`` (a parsed lenssim TOML lens file)."""
    for key in raw:
        if key not in TOP_KEYS:
            raise unknown_key_error(source, "", key, TOP_KEYS)
    head = raw.get("lens", {})
    if not isinstance(head, dict):
        raise TypeMismatchError(source, "lens", "must be a table ([lens] with name, citation, units)")
    for key in head:
        if key not in LENS_KEYS:
            raise unknown_key_error(source, "lens.", key, LENS_KEYS)
    for key in ("name", "citation", "units"):
        if key in head and not isinstance(head[key], str):
            raise TypeMismatchError(source, f"lens.{key}", f"must be a string (got {type(head[key]).__name__})")
    if head.get("units", "mm") != "mm":
        raise RangeError(
            source,
            "lens.units",
            f'must be "mm" (got {head["units"]!r}); every length of a lenssim lens file is in millimetres',
        )
    if "surfaces" not in raw:
        raise MissingKeyError(
            source, "surfaces", "missing: a lens lists its surfaces as [[surfaces]] tables, object side first"
        )
    rows = raw["surfaces"]
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise TypeMismatchError(source, "surfaces", "must be a list of tables ([[surfaces]])")
    surfaces = tuple(_surface(row, source, f"surfaces[{i}]") for i, row in enumerate(rows))
    return Prescription(
        name=head.get("name") or default_name, surfaces=surfaces, source=source, citation=head.get("citation", "")
    )


def _surface(row: dict, source: str, where: str) -> Surface:
    for key in row:
        if key not in SURFACE_KEYS:
            raise unknown_key_error(source, f"{where}.", key, SURFACE_KEYS)
    for key in REQUIRED_SURFACE_KEYS:
        if key not in row:
            raise MissingKeyError(
                source, f"{where}.{key}", "missing (every surface has radius_mm, thickness_mm and semi_diameter_mm)"
            )
    radius = _number(row["radius_mm"], source, f"{where}.radius_mm")
    thickness = _number(row["thickness_mm"], source, f"{where}.thickness_mm")
    semi = _number(row["semi_diameter_mm"], source, f"{where}.semi_diameter_mm")
    if not semi > 0:
        raise RangeError(source, f"{where}.semi_diameter_mm", f"must be > 0 (got {semi:g})")
    conic = _number(row.get("conic", 0.0), source, f"{where}.conic")
    aspheric = row.get("aspheric", [])
    if not isinstance(aspheric, list) or len(aspheric) > MAX_ASPHERIC_TERMS:
        raise TypeMismatchError(
            source, f"{where}.aspheric", f"must be a list of at most {MAX_ASPHERIC_TERMS} numbers, A4 … A16"
        )
    aspheric = tuple(_number(a, source, f"{where}.aspheric[{j}]") for j, a in enumerate(aspheric))
    while aspheric and aspheric[-1] == 0:
        aspheric = aspheric[:-1]
    stop = row.get("stop", False)
    if not isinstance(stop, bool):
        raise TypeMismatchError(source, f"{where}.stop", f"must be true or false (got {stop!r})")
    medium = medium_from_spec(row["medium"], source, f"{where}.medium") if "medium" in row else AIR
    return Surface(
        radius_mm=radius,
        thickness_mm=thickness,
        medium=medium,
        semi_diameter_mm=semi,
        conic=conic,
        aspheric=aspheric,
        is_stop=stop,
        where=where,
    )


def _number(value, source: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeMismatchError(source, key, f"must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value):
        raise RangeError(source, key, f"must be a finite number (got {value})")
    return value
