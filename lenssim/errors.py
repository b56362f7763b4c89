"""Errors that reach the user as one line and exit status 2 (no traceback)."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user: a scene file, a flag, a data file.

    ``str(err)`` is the whole one-line message, e.g.
    ``scenes/x.toml: camera.f_number: must be > 0 (got -2)``.
    """

    exit_code = 2


class ConfigError(UserError):
    """A problem with one key of one configuration file."""

    def __init__(self, source: str | None, key: str | None, message: str):
        self.source, self.key, self.message = source, key, message
        where = ": ".join(p for p in (source, key) if p)
        super().__init__(f"{where}: {message}" if where else message)
