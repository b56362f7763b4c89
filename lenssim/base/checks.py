"""Checks of a number a user gives by name (a command-line flag, an API argument): each raises a
one-line :class:`~lenssim.base.errors.UserError` naming it (exit status 2), before anything is
rendered or written. The library's own modules use these; :mod:`lenssim.commands.flags` adds the
flags' parsing on top."""

from __future__ import annotations

import math

from lenssim.base.errors import UserError


def positive(value: float | None, name: str, maximum: float = math.inf) -> float | None:
    """A finite number > 0 (and <= ``maximum``), or None when ``name`` was not given."""
    if value is not None and not (math.isfinite(value) and 0 < value <= maximum):
        bound = f" and <= {maximum:g}" if math.isfinite(maximum) else ""
        raise UserError(f"{name}: must be a finite number > 0{bound} (got {value:g})")
    return value
