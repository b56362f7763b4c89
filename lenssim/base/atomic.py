"""Write files under a temporary name in the same folder, rename when complete.

A reader (or a resumed batch) never sees a half-written output: either the old file, no file,
or the complete new one. ``os.replace`` is atomic on POSIX within one file system.

Files that belong together (one frame's EXR, PNG, raw files and JSON) are written inside
:func:`file_set`: each goes to its temporary name first, and only when every one is written
and fsynced are they renamed into place, the last one written (the JSON) last. A failure
before that leaves no file of the set under its final name (an older complete set stays);
a failure while renaming removes every file of the set. The last file is the set's commit
marker: its old version is removed before the others are renamed, so a process killed in the
middle of the renames leaves a set without its JSON, which counts as not written.

Temporary names are ``.lenssim-tmp-p<pid>h<host>-<stem>-<random><suffix>``: the writer's
process id and an 8-hex tag of its host name. :func:`remove_stale_temps` removes those of
writers that are gone (a killed render), never those of a live writer on this host.

Writing errors of the system (a full disk, a read-only file system) are raised as
:class:`lenssim.base.errors.OutputError` naming the final path: ``<path>: <reason>``.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from lenssim.base.errors import output_error

#: Every temporary file lenssim writes starts with this.
TMP_PREFIX = ".lenssim-tmp-"
_OWNER = re.compile(re.escape(TMP_PREFIX) + r"p(\d+)h([0-9a-f]{8})-")
#: Seconds after which a temporary file of another host counts as abandoned (its writer's
#: process cannot be checked from here; writing one frame set takes seconds, not an hour).
FOREIGN_STALE_S = 3600.0

_SET = threading.local()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success fsync and rename it to ``path``
    (inside :func:`file_set`: fsync it and leave the rename to the set's commit).

    On any exception the temporary file is removed and ``path`` is left untouched; an OS
    error (also one a library reports in another exception's message) becomes an
    :class:`~lenssim.base.errors.OutputError` naming ``path``. The temporary name keeps the final
    suffix so libraries that pick a format by extension (OpenEXR, Pillow, tifffile) still work.
    """
    path = Path(path)
    _make_folder(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{temp_prefix()}{path.stem}-", suffix=path.suffix, dir=path.parent)
    except OSError as exc:
        raise output_error(exc, path.parent) from None
    os.close(fd)
    tmp_path = Path(tmp)
    files = getattr(_SET, "files", None)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        if files is not None:
            files.add(tmp_path, path)
        else:
            os.replace(tmp_path, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        err = output_error(exc, path)
        if err is not None and err is not exc:
            raise err from None
        raise


class FileSet:
    """Temporary files waiting to be renamed into place together (see :func:`file_set`)."""

    def __init__(self) -> None:
        self.pending: list[tuple[Path, Path]] = []  # (temporary, final), in writing order

    def add(self, tmp: Path, final: Path) -> None:
        self.pending.append((tmp, final))

    def discard(self) -> None:
        """Remove every temporary file of the set (after a failed write)."""
        for tmp, _ in self.pending:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self.pending = []

    def commit(self) -> None:
        """Rename every file into place, the last one written last (see the module notes)."""
        finals = [final for _, final in self.pending]
        if not finals:
            return
        current = finals[-1]
        try:
            if len(finals) > 1:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(finals[-1])  # an older set is no longer complete from here on
            while self.pending:
                tmp, current = self.pending[0]
                os.replace(tmp, current)
                self.pending.pop(0)
            for folder in dict.fromkeys(f.parent for f in finals):
                _fsync_folder(folder)
        except BaseException as exc:
            self.discard()
            for final in finals:  # no file of this set under its final name
                with contextlib.suppress(OSError):
                    final.unlink()
            err = output_error(exc, current)
            if err is not None and err is not exc:
                raise err from None
            raise


@contextlib.contextmanager
def file_set() -> Iterator[FileSet]:
    """Collect every :func:`atomic_path` write of this thread and commit them together when the
    block ends without an exception; on an exception remove them all. A ``file_set`` inside
    another joins the outer one."""
    outer = getattr(_SET, "files", None)
    if outer is not None:
        yield outer
        return
    files = _SET.files = FileSet()
    try:
        yield files
        _SET.files = None
        files.commit()
    except BaseException:
        files.discard()
        raise
    finally:
        _SET.files = None


def _fsync_folder(folder: Path) -> None:
    """Make the renames in ``folder`` durable (file systems that cannot fsync a folder are skipped)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF, errno.EACCES):
            raise
    finally:
        os.close(fd)


def _make_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:  # a file (or a link to one) where the folder should be
        raise output_error(NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR)), folder) from None
    except OSError as exc:
        raise output_error(exc, folder) from None


def _host_tag() -> str:
    return hashlib.sha256(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]


def temp_prefix() -> str:
    """The start of this process's temporary names: ``.lenssim-tmp-p<pid>h<host>-``."""
    return f"{TMP_PREFIX}p{os.getpid()}h{_host_tag()}-"


def _pid_alive(pid: int) -> bool:
    if os.name != "posix":  # no signal-0 probe: treat as alive (the age rule still applies elsewhere)
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, under another user
        return True
    return True


def is_stale_temp(path: Path, now: float | None = None, foreign_age_s: float = FOREIGN_STALE_S) -> bool:
    """Whether ``path`` (a lenssim temporary file) was left by a writer that is gone: its process
    on this host is not running, or it is another host's and older than ``foreign_age_s``
    seconds. A name without an owner (written by lenssim before 2026-12) always is."""
    m = _OWNER.match(path.name)
    if m is None:
        return path.name.startswith(TMP_PREFIX)
    if m.group(2) == _host_tag():
        return int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1)))
    try:
        age = (time.time() if now is None else now) - path.lstat().st_mtime
    except OSError:
        return False
    return age > foreign_age_s


def remove_stale_temps(folder: str | os.PathLike, foreign_age_s: float = FOREIGN_STALE_S) -> list[Path]:
    """Remove the stale lenssim temporary files in ``folder`` (see :func:`is_stale_temp`);
    returns them. Only names starting with ``.lenssim-tmp-``; errors are ignored."""
    removed: list[Path] = []
    now = time.time()
    try:
        entries = list(Path(folder).glob(TMP_PREFIX + "*"))
    except OSError:
        return removed
    for p in entries:
        with contextlib.suppress(OSError):
            if not p.is_dir() and is_stale_temp(p, now, foreign_age_s):
                p.unlink()
                removed.append(p)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))
