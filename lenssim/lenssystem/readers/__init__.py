"""Every way a lens gets into lenssim: :func:`load_lens` reads a lens file by its suffix and
validates the prescription (:mod:`lenssim.lenssystem.validate`).

``.toml``  lenssim's own format (:mod:`.toml_lens`): real glass names, conics, aspheres
``.dat``   pbrt-v4 lens files (:mod:`.pbrt_dat`): spheres, one index per glass (no dispersion)
``.zmx``   the sequential subset of Zemax files (:mod:`.zemax_zmx`): STANDARD and EVENASPH
"""

from __future__ import annotations

import os
from pathlib import Path

from lenssim.base.errors import ChoiceError
from lenssim.lenssystem.prescription import Prescription
from lenssim.lenssystem.readers.pbrt_dat import read_pbrt_lens
from lenssim.lenssystem.readers.toml_lens import read_toml_lens
from lenssim.lenssystem.readers.zemax_zmx import read_zemax_lens
from lenssim.lenssystem.validate import validate

#: Lens file suffixes (lower case) and their readers.
READERS = {".toml": read_toml_lens, ".dat": read_pbrt_lens, ".zmx": read_zemax_lens}


def load_lens(path: str | os.PathLike, source: str | None = None) -> Prescription:
    """The validated prescription in the lens file ``path``, read by its suffix (any case).

    ``source`` is the file as the user named it (e.g. the scene's ``camera.lens_file``, or that
    path relative to the working folder), used in every message and kept as
    ``Prescription.source``; default ``str(path)``. Raises :class:`lenssim.base.errors.ConfigError`
    (one line: the file, the line or surface, what is wrong and what is allowed)."""
    source = str(path) if source is None else source
    suffix = Path(path).suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        raise ChoiceError(
            source, None, f"unknown lens file type {suffix or '(no suffix)'!r} (one of {', '.join(READERS)})"
        )
    return validate(reader(path, source), source)


__all__ = ["READERS", "load_lens", "read_pbrt_lens", "read_toml_lens", "read_zemax_lens", "validate"]
