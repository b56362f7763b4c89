r"""Input files a user names: whether a path names an existing file (for any text the path may
hold), reading one safely (a regular file of bounded size), a TOML file read with its errors as
one-line :class:`~lenssim.base.errors.ConfigError`\ s, and a file a scene names resolved and checked."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from lenssim.base.errors import ConfigError


def is_file(path: str | os.PathLike) -> bool:
    """``Path(path).is_file()``, and False too where the system refuses the name itself (longer
    than the file system allows, a component that is a file): ``Path.is_file`` raises OSError there.
    No such file can exist, so callers report it as not found."""
    try:
        return Path(path).is_file()
    except OSError:
        return False


def exists(path: str | os.PathLike) -> bool:
    """``Path(path).exists()``, False where the system refuses the name (see :func:`is_file`)."""
    try:
        return Path(path).exists()
    except OSError:
        return False


#: The largest text file lenssim reads as input (a scene, sweep or sensor file, a JSON index),
#: bytes: real ones are kilobytes; a larger one is refused before it is read (a 50 MB TOML file
#: took ~12 s to parse only to be refused for its keys).
MAX_TEXT_BYTES = 16 << 20


class NotReadable(Exception):
    """A path that names no regular file lenssim will read; ``str(err)`` says why in a few words
    (``is a folder, not a file``), for the caller's one-line message that names its file and key."""


def read_bytes(path: str | os.PathLike, max_bytes: int = MAX_TEXT_BYTES) -> bytes:
    """The contents of the regular file ``path`` (links followed), at most ``max_bytes`` long.

    Raises :class:`NotReadable` for a missing file, a folder, a device, a fifo or a socket
    (reading ``/dev/zero`` never ends, opening a fifo waits for a writer), a file larger than
    ``max_bytes`` or one the system will not read (the system's reason)."""
    import stat

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise NotReadable("file not found") from None
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte, a component that is a file
        raise NotReadable(f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise NotReadable("is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise NotReadable("is not a regular file (a device, a fifo or a socket)")
    if st.st_size > max_bytes:
        raise NotReadable(f"is {st.st_size / 2**20:.1f} MiB; input files of at most {max_bytes >> 20} MiB are read")
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise NotReadable(f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:  # grew since the stat
        raise NotReadable(f"is larger than {max_bytes >> 20} MiB; input files of at most that are read")
    return data


def read_text(path: str | os.PathLike, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """:func:`read_bytes` decoded as UTF-8; :class:`NotReadable` when it is not UTF-8 text."""
    data = read_bytes(path, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise NotReadable(f"is not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x})") from None


#: What a parser raises for input nested deeper than Python's recursion limit (tomllib and json
#: recurse per level of ``[`` / ``{``): a bad file, not a bug.
NESTED_TOO_DEEPLY = "nested too deeply (arrays or tables inside each other, hundreds of levels)"


def read_toml(path: str | os.PathLike) -> dict:
    """Read a TOML file; errors become ``file:line:col: message`` ConfigErrors."""
    path = Path(path)
    try:
        text = read_text(path)  # a regular file only (not /dev/zero, not a fifo), at most 16 MiB
    except NotReadable as exc:
        reason = str(exc)
        raise ConfigError(str(path), None, reason if reason == "file not found" else f"cannot read: {reason}") from None
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ConfigError(str(path), None, f"malformed TOML: {NESTED_TOO_DEEPLY}") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        line = getattr(exc, "lineno", None)
        col = getattr(exc, "colno", None)
        if line is None:
            import re

            m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
            if m:
                line, col = int(m.group(1)), int(m.group(2))
        msg = msg.split(" (at line")[0]
        where = f"{path}:{line}:{col}" if line else str(path)
        raise ConfigError(where, None, f"malformed TOML: {msg}") from None


def resolve_file(source, key, value, base_dir: Path, suffixes=None) -> Path:
    """Resolve ``value`` relative to the scene file's folder; check it exists and its type."""
    path = Path(os.path.expanduser(value))
    if not path.is_absolute():
        path = base_dir / path
    if suffixes and path.suffix.lower() not in suffixes:
        raise ConfigError(
            source, key, f"unsupported file type {path.suffix!r} for {value!r}; allowed: {', '.join(suffixes)}"
        )
    if not is_file(path):
        raise ConfigError(source, key, f"file not found: {path}")
    if not os.access(path, os.R_OK):
        raise ConfigError(source, key, f"file not readable: {path}")
    return path
