"""Whether a path that a user wrote names an existing file, for any text the path may hold."""

from __future__ import annotations

import os
from pathlib import Path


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
