"""The JSON ground truth and indexes: lists of numbers on one line, non-finite numbers as
null / "inf" / "-inf", written atomically; and the TOML writer (tomli-w) for the few TOML files
lenssim writes (a calib dataset's ``scene.toml``, dof/dolly sweep records)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from lenssim.base.atomic import write_text


def jsonable(obj):
    """``obj`` with numpy values, paths and non-finite floats made JSON (and TOML) friendly."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if all(type(v) is int or (type(v) is float and math.isfinite(v)) for v in obj):
            return list(obj)  # plain numbers (per-line poses, IMU samples): no recursion
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating,)):
        obj = float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


_NUMBER_LIST = re.compile(r"\[\s*([-+0-9.eE, \n\"infa]+?)\s*\]")


def dumps(data: dict) -> str:
    """JSON with indentation, but lists of numbers (matrix rows, vectors) on one line.

    The text is what ``json.dumps(indent=2)`` gives with each innermost list of numbers joined
    onto one line; lists of plain numbers are written by the C encoder in one piece (Python's
    indenting encoder is pure Python, slow on a rolling shutter's per-line arrays)."""
    text = _indented(jsonable(data), 0)
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(p.strip() for p in m.group(1).split(",")) + "]", text)


def _plain_numbers(items) -> bool:
    return bool(items) and all(type(v) is int or type(v) is float for v in items)


def _indented(obj, level: int) -> str:
    """``json.dumps(obj, indent=2, ensure_ascii=False)`` at nesting ``level``, except that a
    non-empty list of plain numbers is written on one line."""
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        pad, inner = "  " * level, "  " * (level + 1)
        items = (f"{inner}{json.dumps(str(k), ensure_ascii=False)}: {_indented(v, level + 1)}" for k, v in obj.items())
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list):
        if not obj:
            return "[]"
        if _plain_numbers(obj):
            return json.dumps(obj)
        pad, inner = "  " * level, "  " * (level + 1)
        return "[\n" + ",\n".join(inner + _indented(v, level + 1) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj, ensure_ascii=False)


def toml_text(document: dict, comment: str = "") -> str:
    """A TOML document for ``document`` (a dict of TOML values; numpy values become plain ones),
    written by tomli-w, the one TOML writer of lenssim, with ``comment`` lines on top."""
    import tomli_w

    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + tomli_w.dumps(jsonable(document))


def write_json(path, data: dict) -> None:
    write_text(path, dumps(data) + "\n")


def read_json(path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))
