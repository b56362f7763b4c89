"""``manifest.jsonl``: one JSON line per finished frame, appended atomically; resume checks.

Each line is one complete JSON object written with a single ``write`` on an ``O_APPEND``
descriptor and fsynced before the next frame is counted as done. A kill can only leave a
torn *last* line (no newline at its end); :func:`read` ignores it and :class:`Manifest`
truncates it away before appending, so the file stays one valid object per line. A write
the system refuses (a full disk) is cut back to the last complete line and raised as
:class:`~lenssim.base.errors.OutputError` naming the manifest.

A record::

    {"index": 3, "name": "frame_0003", "status": "ok" | "error",
     "params": {"camera.position": [...], "render.seed": 4},
     "files": [{"path": "frame_0003.exr", "bytes": 123, "sha256": "..."}, ...],
     "wall_time_s": 0.41, "render_time_s": 0.37, "error": null, "worker": "host:pid"}

Paths are relative to the batch folder. The last record of a frame wins.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError, UserError, output_error
from lenssim.base.names import check_relative_file

MANIFEST = "manifest.jsonl"
BATCH_INFO = "batch.json"


def sha256_file(path: str | os.PathLike, bufsize: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(bufsize):
            h.update(chunk)
    return h.hexdigest()


def file_entry(path: Path, out_dir: Path) -> dict:
    return {"path": path.relative_to(out_dir).as_posix(), "bytes": path.stat().st_size, "sha256": sha256_file(path)}


def read(path: str | os.PathLike) -> dict[int, dict]:
    """Frame index → its last complete record; torn or foreign lines are skipped."""
    path = Path(path)
    out: dict[int, dict] = {}
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return out
    for line in data.split(b"\n")[:-1]:  # the last piece is empty or a torn line
        try:
            rec = json.loads(line)
        except (ValueError, UnicodeDecodeError, RecursionError):  # RecursionError: nested too deeply
            continue
        if isinstance(rec, dict) and isinstance(rec.get("index"), int):
            out[rec["index"]] = rec
    return out


def _outside_folder(name) -> bool:
    """True unless ``name`` is a relative path of plain file names (a manifest cannot point
    the check at a file outside the batch folder)."""

    try:
        check_relative_file(name, None, None)
    except ConfigError:
        return True
    return False


def verify(record: dict, out_dir: Path) -> str | None:
    """None when every file of an ``ok`` record exists with its recorded size and SHA-256;
    otherwise why the frame must be rendered again."""
    if record.get("status") != "ok":
        return f"status {record.get('status')}"
    files = record.get("files") or []
    if not files:
        return "no files recorded"
    if not isinstance(files, list):
        return f"the recorded files are not a list: {files!r:.80}"
    for f in files:
        if not isinstance(f, dict) or _outside_folder(f.get("path")):
            return f"a recorded file name is not a file inside the folder: {f!r:.80}"
        p = out_dir / f["path"]
        try:
            size = p.stat().st_size
        except OSError:
            return f"{f['path']} is missing"
        if size != f.get("bytes"):
            return f"{f['path']} has {size} bytes, recorded {f.get('bytes')}"
        if sha256_file(p) != f.get("sha256"):
            return f"{f['path']} does not match its SHA-256"
    return None


def check_index_file(path: Path) -> None:
    """Refuse a batch folder whose ``manifest.jsonl`` or ``batch.json`` is there but is not a
    regular file: a link (appending to it would write wherever it points), a folder, a fifo (opening
    it waits for a writer) or a device. A :class:`~lenssim.base.errors.ConfigError` naming the file."""
    import stat

    try:
        st = os.lstat(path)
    except OSError:  # not there (or -o under a file: creating the folder reports that, exit 1)
        return
    if stat.S_ISLNK(st.st_mode):
        raise ConfigError(
            str(path),
            None,
            "is a symbolic link; a batch folder's own files must be regular files "
            "(remove the link or choose another -o)",
        )
    if not stat.S_ISREG(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise ConfigError(
            str(path),
            None,
            f"is {what}; a batch folder's own files must be regular files (remove it or choose another -o)",
        )


def read_info(path: Path) -> dict:
    """``batch.json`` (see :func:`check_index_file`) as a dict whose ``sweep_sha256``, when there, is
    a string; a :class:`~lenssim.base.errors.ConfigError` naming the file (and key) otherwise."""

    check_index_file(path)
    try:
        info = json.loads(inputfile.read_text(path))
    except inputfile.NotReadable as exc:
        raise ConfigError(str(path), None, str(exc)) from None
    except RecursionError:
        raise ConfigError(str(path), None, f"not JSON: {inputfile.NESTED_TOO_DEEPLY}") from None
    except ValueError as exc:
        raise ConfigError(
            str(path),
            None,
            f"not JSON ({exc}); it is written by lenssim batch: render into a "
            "new folder, or remove it to resume without the check",
        ) from None
    if not isinstance(info, dict):
        raise ConfigError(str(path), None, f"not a batch.json: expected a JSON object, got {type(info).__name__}")
    if "sweep_sha256" in info and not isinstance(info["sweep_sha256"], str):
        raise ConfigError(
            str(path), "sweep_sha256", f"must be the sweep's SHA-256 as a string (got {info['sweep_sha256']!r:.80})"
        )
    return info


class Manifest:
    """Append-only writer (one process writes the manifest: the batch's coordinator).

    Holds an exclusive ``flock`` on the manifest while open, so a second batch started on
    the same folder stops with a one-line error instead of interleaving with the first.
    """

    def __init__(self, path: str | os.PathLike):

        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # O_NOFOLLOW: a manifest.jsonl planted as a link would have us append outside the folder
            self._fd: int | None = os.open(
                self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644
            )
        except OSError as exc:
            self._fd = None
            raise output_error(exc, self.path) from None
        try:
            import fcntl

            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX
            pass
        except OSError:
            os.close(self._fd)
            self._fd = None

            raise UserError(f"{self.path}: another lenssim batch is writing this folder") from None
        try:
            self._repair()
        except OSError as exc:
            self.close()
            raise output_error(exc, self.path) from None

    def _repair(self) -> None:
        """Cut a torn last line (a kill during a write) so appends start on a fresh line."""
        try:
            size = self.path.stat().st_size
        except FileNotFoundError:
            return
        if size == 0:
            return
        with open(self.path, "rb+") as fh:
            fh.seek(max(0, size - 1))
            if fh.read(1) == b"\n":
                return
            fh.seek(0)
            data = fh.read()
            keep = data.rfind(b"\n") + 1
            fh.truncate(keep)
            fh.flush()
            os.fsync(fh.fileno())

    def append(self, record: dict) -> None:
        """Write one record as one line and fsync it; a refused write leaves the file as it was."""
        line = (json.dumps(record, sort_keys=True, ensure_ascii=False, default=str) + "\n").encode("utf-8")
        view = memoryview(line)
        assert self._fd is not None, "the manifest is closed"
        size = os.fstat(self._fd).st_size
        try:
            while view:  # a regular-file write is complete in practice; loop for safety
                n = os.write(self._fd, view)
                view = view[n:]
            os.fsync(self._fd)
        except OSError as exc:
            try:  # no torn line: cut back to the last complete one (frees space, works on a full disk)
                os.ftruncate(self._fd, size)
            except OSError:
                pass  # the next Manifest() cuts it (see _repair)
            raise output_error(exc, self.path) from None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
