"""Reading a lens file's text: a regular file, at most :data:`MAX_LENS_BYTES`, decoded."""

from __future__ import annotations

import codecs
import os

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError

#: The largest lens file read, bytes (real prescriptions are a few kilobytes; Zemax files with
#: their tolerance and merit-function data some hundred).
MAX_LENS_BYTES = 4 << 20


def read_lens_text(path: str | os.PathLike, source: str, *, utf16: bool = False) -> str:
    """The text of the lens file ``path`` (``source``: the file as the user named it, for
    messages). UTF-8 (a BOM is skipped); with ``utf16`` also UTF-16 (with a BOM, or without
    one when the first line's bytes alternate with NULs, as OpticStudio writes ``.zmx`` files)
    and, failing UTF-8, Latin-1 (older Zemax files are in a Windows code page; their keywords are
    ASCII)."""
    try:
        data = inputfile.read_bytes(path, MAX_LENS_BYTES)
    except inputfile.NotReadable as exc:
        reason = str(exc)
        raise ConfigError(source, None, reason if reason == "file not found" else f"cannot read: {reason}") from None
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8) :]
    elif utf16 and (data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)) or b"\x00" in data[:64]):
        encoding = (
            "utf-16"
            if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
            else ("utf-16-le" if data[1:2] == b"\x00" else "utf-16-be")
        )
        try:
            return data.decode(encoding)
        except UnicodeDecodeError as exc:
            raise ConfigError(source, None, f"is not UTF-16 text (byte {exc.start})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if utf16:
            return data.decode("latin-1")
        raise ConfigError(source, None, f"is not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x})") from None
