"""A ``[set]`` table (a sweep's or a calibration set's fixed overrides) as dotted keys."""

from __future__ import annotations


def flatten_set(table: dict, prefix: str = "") -> dict:
    """``[set]`` accepts quoted dotted keys (``"camera.f_number" = 2.8``) or nested tables
    (unquoted ``camera.f_number = 2.8`` is a nested table in TOML); both become dotted keys.
    A table with a ``type`` (a material, a texture) is a value, not a level of keys."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "type" not in v:
            out.update(flatten_set(v, key + "."))
        else:
            out[key] = v
    return out
