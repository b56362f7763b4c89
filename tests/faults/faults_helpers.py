"""Small scenes, a tmpfs of a chosen free space, and output checks for the fault tests.

A uniquely named module (not conftest) so `from faults_helpers import ...` cannot pick up
another folder's helpers when the whole tests tree runs.

The tmpfs tests need `mount` (root on Linux); where mounting is not permitted they skip.
"""

import contextlib
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from scene_toml import checker, pinhole, scene_toml

TMP_PREFIX = ".lenssim-tmp-"
PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096

SCENE = "\n" + scene_toml(
    {"spp": 1, "seed": 5},
    pinhole([64, 48], [0.1, 0.2, -2], fx_px=70.0),
    objects=[{"type": "cube", "scale": 0.4, "rotation_deg": [20, 30, 0], "material": checker(0.1, 0.8, (4.0, 4.0))}],
    lights=[{"type": "constant", "radiance": 0.7}],
)

SWEEP = """
scene = "s.toml"
name = "f_{index:02d}"
[[axes]]
kind = "grid"
[axes.values]
"render.seed" = [1, 2, 3]
"""


def write_inputs(folder: Path) -> tuple[Path, Path]:
    """``s.toml`` (a 64×48, 1-spp scene) and ``sw.toml`` (3 frames of it) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "s.toml").write_text(SCENE)
    (folder / "sw.toml").write_text(SWEEP)
    return folder / "s.toml", folder / "sw.toml"


def lenssim(*args, timeout=120) -> subprocess.CompletedProcess:
    """Run ``python -m lenssim ARGS`` in a fresh process; stdout and stderr as text."""
    return subprocess.run(
        [sys.executable, "-m", "lenssim", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip()]


def assert_one_line_error(proc_or_rc, stderr=None, rc=1) -> str:
    """Exit status ``rc``, exactly one line on stderr, no traceback; returns that line."""
    code = proc_or_rc if stderr is not None else proc_or_rc.returncode
    err = stderr if stderr is not None else proc_or_rc.stderr
    assert code == rc, err
    assert "Traceback" not in err, err
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("lenssim: error: "), err
    return lines[0]


def pages(path: Path) -> int:
    return -(-path.stat().st_size // PAGE)


def temp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(TMP_PREFIX + "*"))


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stable_json(path: Path) -> dict:
    """A frame's truth without its wall time and stage timings (the values that differ between runs)."""
    data = json.loads(path.read_text())
    data.get("render", {}).pop("wall_time_s", None)
    data.get("render", {}).pop("timings_s", None)
    return data


def assert_same_frame(out: Path, ref: Path, stem: str, exts=("exr", "png")) -> None:
    """Byte-identical images, identical truth (minus the wall time) in ``out`` and ``ref``."""
    for ext in exts:
        assert digest(out / f"{stem}.{ext}") == digest(ref / f"{stem}.{ext}"), (stem, ext)
    assert stable_json(out / f"{stem}.json") == stable_json(ref / f"{stem}.json"), stem


class Tmpfs:
    """A mounted tmpfs; :meth:`leave_free` fills it so that exactly N pages remain."""

    def __init__(self, path: Path):
        self.path = path
        self.fill = path / "fill.bin"

    def free_pages(self) -> int:
        st = os.statvfs(self.path)
        return st.f_bavail * st.f_frsize // PAGE

    def leave_free(self, n: int) -> None:
        self.fill.unlink(missing_ok=True)
        total = self.free_pages()
        assert total > n, (total, n)
        with open(self.fill, "wb") as fh:
            fh.write(b"\0" * ((total - n) * PAGE))
        assert self.free_pages() == n

    def free_all(self) -> None:
        self.fill.unlink(missing_ok=True)

    def read_only(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True, capture_output=True)


@contextlib.contextmanager
def mounted_tmpfs(where: Path, size: str = "2m"):
    """Mount a tmpfs of ``size`` at ``where``; skip the test where that is not permitted."""
    if sys.platform != "linux" or os.geteuid() != 0:
        pytest.skip("tmpfs fault tests need root on Linux (mount)")
    where.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size},mode=0755", "lenssim-faults", str(where)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield Tmpfs(where)
    finally:
        if subprocess.run(["umount", str(where)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(where)], capture_output=True)
