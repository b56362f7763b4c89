"""lenssim.base.atomic: files of one set renamed into place together, stale temporary files, OS errors
turned into one-line OutputErrors naming the final path."""

import errno
import os
import subprocess
import sys

import pytest

from lenssim.base import atomic
from lenssim.base.errors import OutputError, output_error

NAMES = ("f.exr", "f.png", "f.json")


def final_names(folder):
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith(atomic.TMP_PREFIX))


def temp_names(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(atomic.TMP_PREFIX))


def write_set(folder, payload=b"new", fail_at=None):
    """Write f.exr, f.png, f.json in one set; raise OSError(ENOSPC) while writing file ``fail_at``."""
    with atomic.file_set():
        for i, name in enumerate(NAMES):
            with atomic.atomic_path(folder / name) as tmp:
                tmp.write_bytes(payload + name.encode())
                if i == fail_at:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_set_appears_only_when_complete(tmp_path):
    seen = []
    with atomic.file_set():
        for name in NAMES:
            with atomic.atomic_path(tmp_path / name) as tmp:
                tmp.write_bytes(name.encode())
            seen.append((final_names(tmp_path), len(temp_names(tmp_path))))
    assert seen == [([], 1), ([], 2), ([], 3)]  # nothing under a final name before the end
    assert final_names(tmp_path) == sorted(NAMES) and temp_names(tmp_path) == []
    assert (tmp_path / "f.png").read_bytes() == b"f.png"


@pytest.mark.parametrize("fail_at", [0, 1, 2])
def test_failure_before_commit_leaves_nothing_new(tmp_path, fail_at):
    with pytest.raises(OutputError) as info:
        write_set(tmp_path, fail_at=fail_at)
    assert str(info.value) == f"{tmp_path / NAMES[fail_at]}: No space left on device"
    assert final_names(tmp_path) == [] and temp_names(tmp_path) == []


def test_failure_before_commit_keeps_an_older_complete_set(tmp_path):
    write_set(tmp_path, b"old")
    with pytest.raises(OutputError):
        write_set(tmp_path, b"new", fail_at=2)
    assert [(tmp_path / n).read_bytes() for n in NAMES] == [b"old" + n.encode() for n in NAMES]
    assert temp_names(tmp_path) == []


@pytest.mark.parametrize("fail_rename", [0, 1, 2])
def test_failure_while_renaming_removes_the_whole_set(tmp_path, monkeypatch, fail_rename):
    write_set(tmp_path, b"old")
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) - 1 == fail_rename:
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OutputError) as info:
        write_set(tmp_path, b"new")
    assert str(info.value) == f"{tmp_path / NAMES[fail_rename]}: Input/output error"
    assert final_names(tmp_path) == [] and temp_names(tmp_path) == []  # no mixed old/new set


def test_the_last_file_is_the_commit_marker(tmp_path, monkeypatch):
    """Renames: the old JSON goes first, the new JSON comes last, so a kill between the renames
    leaves a set without JSON (never new images beside an old JSON)."""
    write_set(tmp_path, b"old")
    events = []
    real_replace, real_unlink = os.replace, os.unlink
    monkeypatch.setattr(
        os, "replace", lambda s, d: (events.append(("replace", os.path.basename(d))), real_replace(s, d))[1]
    )
    monkeypatch.setattr(
        os, "unlink", lambda p, *a, **k: (events.append(("unlink", os.path.basename(p))), real_unlink(p, *a, **k))[1]
    )
    write_set(tmp_path, b"new")
    assert events == [("unlink", "f.json"), ("replace", "f.exr"), ("replace", "f.png"), ("replace", "f.json")]


def test_a_set_inside_a_set_joins_it(tmp_path):
    with atomic.file_set() as outer:
        atomic.write_bytes(tmp_path / "a.exr", b"a")
        with atomic.file_set() as inner:
            atomic.write_bytes(tmp_path / "a.json", b"j")
        assert inner is outer and final_names(tmp_path) == []
    assert final_names(tmp_path) == ["a.exr", "a.json"]


def test_a_single_write_outside_a_set_renames_at_once(tmp_path):
    atomic.write_text(tmp_path / "x.txt", "x")
    assert final_names(tmp_path) == ["x.txt"] and temp_names(tmp_path) == []


def test_library_errors_with_an_os_reason_name_the_final_path(tmp_path):
    exr = RuntimeError(
        f'Failed to write pixel data to image file "{tmp_path}/.lenssim-tmp-x.exr". No space left on device.'
    )
    assert str(output_error(exr, "renders/x/x.exr")) == "renders/x/x.exr: No space left on device"
    assert output_error(RuntimeError("some bug"), "x") is None  # not an OS error: left alone
    assert output_error(ValueError("bad value"), "x") is None
    assert (
        str(output_error(PermissionError(errno.EACCES, "Permission denied", "/tmp/.t"), "o/a.png"))
        == "o/a.png: Permission denied"
    )
    assert OutputError("x").exit_code == 1


def test_temp_names_carry_pid_and_host(tmp_path):
    with atomic.atomic_path(tmp_path / "frame.exr") as tmp:
        assert tmp.name.startswith(atomic.temp_prefix() + "frame-") and tmp.suffix == ".exr"
        assert atomic.temp_prefix() == f".lenssim-tmp-p{os.getpid()}h{atomic._host_tag()}-"
        assert not atomic.is_stale_temp(tmp)  # ours, and we are alive
        assert atomic.remove_stale_temps(tmp_path) == []


def dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temps_only_of_writers_that_are_gone(tmp_path):
    host = atomic._host_tag()
    other_host = "0" * 8 if host != "0" * 8 else "1" * 8
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        files = {
            "dead": f".lenssim-tmp-p{dead_pid()}h{host}-f-abc.exr",  # a killed render here
            "live": f".lenssim-tmp-p{live.pid}h{host}-f-abc.exr",  # a render running now
            "mine": f"{atomic.temp_prefix()}f-abc.png",
            "legacy": ".lenssim-tmp-f_01-abc.exr",  # no owner in the name
            "foreign_new": f".lenssim-tmp-p1h{other_host}-f-abc.exr",  # another host, just now
            "foreign_old": f".lenssim-tmp-p2h{other_host}-f-abc.exr",  # another host, 2 h ago
            "not_ours": "lenssim-tmp-f.exr",
            "user_file": "notes.txt",
        }
        for name in files.values():
            (tmp_path / name).write_bytes(b"x")
        old = (tmp_path / files["foreign_old"]).stat().st_mtime - 7200
        os.utime(tmp_path / files["foreign_old"], (old, old))
        removed = sorted(p.name for p in atomic.remove_stale_temps(tmp_path))
        assert removed == sorted(files[k] for k in ("dead", "legacy", "foreign_old"))
        left = sorted(p.name for p in tmp_path.iterdir())
        assert left == sorted(files[k] for k in ("live", "mine", "foreign_new", "not_ours", "user_file"))
        # the end of a batch (every task over) also takes other hosts' files, whatever their age
        atomic.remove_stale_temps(tmp_path, foreign_age_s=0.0)
        assert files["foreign_new"] not in {p.name for p in tmp_path.iterdir()}
    finally:
        live.kill()
        live.wait()
    atomic.remove_stale_temps(tmp_path)
    assert files["live"] not in {p.name for p in tmp_path.iterdir()}  # its writer has gone now


def test_folder_creation_errors_are_output_errors(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(OutputError, match="Not a directory"):
        atomic.write_text(tmp_path / "file.txt" / "sub" / "a.json", "{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]
