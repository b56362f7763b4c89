"""Errors that reach the user as one line, no traceback: bad input (exit 2), refused outputs (exit 1)."""

from __future__ import annotations

import os
from typing import overload


def one_line(text: str) -> str:
    """``text`` with line breaks and other unprintable characters escaped (a newline as ``\\n``),
    so that a message quoting a user's key, value or path stays one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class UserError(Exception):
    """Bad input from the user: a scene file, a flag, a data file.

    ``str(err)`` is the whole one-line message, e.g.
    ``scenes/x.toml: camera.f_number: must be > 0 (got -2)``; any line break that a quoted
    key, value or path brings in is escaped (:func:`one_line`).
    """

    exit_code = 2

    def __str__(self) -> str:
        return one_line(super().__str__())


class ConfigError(UserError):
    """A problem with one key of one configuration file: ``source`` (the file, or a flag such as
    ``--set``), ``key`` (the dotted key, e.g. ``camera.f_number``) and ``message`` (what is wrong,
    then what is allowed). ``str(err)`` is ``<source>: <key>: <message>``.

    The subclasses say what kind of problem it is, for code that must tell them apart (the
    batch engine: a key that does not exist is the sweep's fault, a bad value one frame's);
    a plain ConfigError is any other (two keys that contradict each other, a missing file)."""

    def __init__(self, source: str | None, key: str | None, message: str):
        self.source, self.key, self.message = source, key, message
        where = ": ".join(p for p in (source, key) if p)
        super().__init__(f"{where}: {message}" if where else message)

    def relocated(self, source: str | None, key: str | None, message: str | None = None) -> ConfigError:
        """The same kind of error (same class, same extra attributes) named at another source
        and key, e.g. a sweep's ``set.<key>`` for an error ``--set`` found; ``message`` replaces
        the message when given."""
        new = self.__class__.__new__(self.__class__)
        new.__dict__.update(self.__dict__)
        ConfigError.__init__(new, source, key, self.message if message is None else message)
        return new

    def __reduce__(self):  # picklable (process pools, Dask), whatever the subclass adds
        return (_rebuild_config_error, (self.__class__, self.__dict__))


def _rebuild_config_error(cls, state):
    err = cls.__new__(cls)
    err.__dict__.update(state)
    ConfigError.__init__(err, state.get("source"), state.get("key"), state.get("message", ""))
    return err


class UnknownKeyError(ConfigError):
    """A key the schema does not have (a typo); the message suggests the nearest valid key.
    ``valid`` holds the keys allowed there."""

    def __init__(self, source, key, message, valid=()):
        self.valid = tuple(valid)
        super().__init__(source, key, message)


class MissingKeyError(ConfigError):
    """A required key is absent."""


class TypeMismatchError(ConfigError):
    """A value of the wrong kind: a string for a number, a table for a list, a list of the wrong
    length, a text ``--set`` cannot read as the key's kind."""


class RangeError(ConfigError):
    """A number outside its range (or not finite)."""


class ChoiceError(ConfigError):
    """A name that is not one of the allowed names (a model, a type, a format)."""


class KeyPathError(ConfigError):
    """A dotted key (``--set``, a sweep's keys) that addresses no value: empty, not settable,
    through a list without an index, an index out of range, into a value that is not a table."""


class OutputError(UserError):
    """The system refused to write an output: a full disk, a read-only file system, ``-o``
    under a regular file, no permission. The input was fine (retrying elsewhere, or after
    freeing space, may work), so the exit status is 1, not 2.

    ``str(err)`` is ``<path>: <the system's reason>``, e.g.
    ``renders/x/x.exr: No space left on device``.
    """

    exit_code = 1


#: errno values whose text (``os.strerror``) a library may put into a non-OSError message
#: (OpenEXR raises ``RuntimeError("Failed to write ... No space left on device.")``).
_REASON_ERRNOS = (
    "ENOSPC",
    "EDQUOT",
    "EROFS",
    "EIO",
    "EACCES",
    "EPERM",
    "EFBIG",
    "ENOTDIR",
    "EISDIR",
    "ENAMETOOLONG",
    "EMFILE",
    "ENFILE",
)


def os_reason(exc: BaseException) -> str | None:
    """The system's reason for a failed write, or None when ``exc`` is no OS error.

    An :class:`OSError` gives its ``strerror``; another exception (a library's
    ``RuntimeError``) counts when its message holds the text of a write errno."""
    import errno
    import os

    if isinstance(exc, OSError):
        return exc.strerror or str(exc) or type(exc).__name__
    if isinstance(exc, UserError) or not isinstance(exc, Exception):
        return None
    text = str(exc)
    for name in _REASON_ERRNOS:
        code = getattr(errno, name, None)
        if code is not None and os.strerror(code) in text:
            return os.strerror(code)
    return None


@overload
def output_error(exc: OSError, path: str | os.PathLike[str]) -> OutputError: ...
@overload
def output_error(exc: BaseException, path: str | os.PathLike[str]) -> OutputError | None: ...
def output_error(exc: BaseException, path: str | os.PathLike[str]) -> OutputError | None:
    """``exc`` (raised while writing ``path``) as an :class:`OutputError` naming ``path``, or
    None when it is no OS error (a bug or bad input: left as it is)."""
    if isinstance(exc, OutputError):
        return exc
    reason = os_reason(exc)
    return None if reason is None else OutputError(f"{path}: {reason}")
