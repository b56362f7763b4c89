"""The one rule for names that become file names (scene names, sweep frame names, ...).

A name from a scene or sweep file is used as a file *stem*: lenssim adds the suffix
(``<name>.exr``, ``<name>_raw.png``) and writes it inside the output folder. So a name must
be a plain file stem: ASCII letters, digits and ``. _ -`` only, not starting with ``.``,
1 to :data:`MAX_STEM_LEN` characters. That excludes ``/`` and ``\\`` (sub-folders, absolute
paths), ``..`` and hidden files (a leading dot), NUL bytes, newlines and other control
characters, spaces, shell and glob characters, and non-ASCII letters (which some file
systems and archive tools normalise or mangle differently). Anything else is refused with
a :class:`~lenssim.base.errors.ConfigError` before any rendering or writing.
"""

from __future__ import annotations

import re

from lenssim.base.errors import ConfigError

#: Longest stem accepted (suffixes such as ``_electrons.exr`` stay well below 255 bytes).
MAX_STEM_LEN = 128
_STEM_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")
RULE = (
    f"must be a plain file name: ASCII letters, digits and . _ - only, not starting with '.', "
    f"1 to {MAX_STEM_LEN} characters"
)


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def file_stem_problem(value) -> str | None:
    """None when ``value`` is a plain file stem; otherwise the reason, e.g.
    ``must be a plain file name: ... (got '../../x')``."""
    if isinstance(value, str) and len(value) <= MAX_STEM_LEN and _STEM_RE.fullmatch(value):
        return None
    return f"{RULE} (got {_shown(value)})"


def check_file_stem(value, source: str | None, key: str | None) -> str:
    """Return ``value`` when it is a plain file stem; raise ``ConfigError(source, key, ...)``
    otherwise (message: ``<source>: <key>: must be a plain file name: ... (got '...')``)."""
    problem = file_stem_problem(value)
    if problem:
        raise ConfigError(source, key, problem)
    return value


def check_relative_file(value, source: str | None, key: str | None) -> str:
    """Return ``value`` when it names a file *inside* a folder: a relative path whose parts
    (``images/0000.png``: ``/``-separated) are each plain file names (:func:`file_stem_problem`,
    so no ``..``, no absolute path, no hidden part). For names read back from a folder's own
    index (a batch manifest, a ``ptc.json``): such an index cannot send a reader elsewhere."""
    parts = value.split("/") if isinstance(value, str) else None
    if not parts or any(file_stem_problem(p) for p in parts):
        raise ConfigError(
            source,
            key,
            "must be a file inside the folder: a relative path of plain file names "
            f"(ASCII letters, digits, . _ -; no '..', no leading '/') (got {_shown(value)})",
        )
    return value
