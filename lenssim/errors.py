"""Errors that reach the user as one line, no traceback: bad input (exit 2), refused outputs (exit 1)."""

from __future__ import annotations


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
    """A problem with one key of one configuration file."""

    def __init__(self, source: str | None, key: str | None, message: str):
        self.source, self.key, self.message = source, key, message
        where = ": ".join(p for p in (source, key) if p)
        super().__init__(f"{where}: {message}" if where else message)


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
_REASON_ERRNOS = ("ENOSPC", "EDQUOT", "EROFS", "EIO", "EACCES", "EPERM", "EFBIG", "ENOTDIR", "EISDIR",
                  "ENAMETOOLONG", "EMFILE", "ENFILE")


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


def output_error(exc: BaseException, path) -> OutputError | None:
    """``exc`` (raised while writing ``path``) as an :class:`OutputError` naming ``path``, or
    None when it is no OS error (a bug or bad input: left as it is)."""
    if isinstance(exc, OutputError):
        return exc
    reason = os_reason(exc)
    return None if reason is None else OutputError(f"{path}: {reason}")
