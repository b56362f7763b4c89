"""Shared helpers for the command-line hardening corpus (tests/hardening/test_command_*.py).

:func:`write_project` lays out a small valid project in a folder: a scene, a thin-lens scene with
slanted-edge targets (dof), a dolly scene, a calibration file, a sweep, a sensor file with its QE
curve, a PNG, and a few malformed files (a binary "image", a binary CSV, a binary TOML). A
:class:`Case` is one malformed input: the command line, the files it changes or adds, and the
words its error line must contain. :func:`assert_refused` runs it through
:func:`lenssim.cli.main` with the working folder inside ``tmp_path`` and asserts what every bad
input must give: exit status 2, exactly one non-empty line on stderr naming the file and the
key or flag, no traceback, nothing on stdout, and no file created, changed or removed anywhere
under ``tmp_path`` (the project, ``-o`` folders, the working folder).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from scene_toml import CONSTANT, SPHERE_SCENE, pinhole, scene_toml

from lenssim.cli import main

REPO = Path(__file__).resolve().parents[2]

SCENE = SPHERE_SCENE

CALIB = scene_toml(
    {"spp": 1},
    pinhole([64, 48], [0.0, 0.0, -0.8], [0.0, 0.0, 0.0], fx_px=60.0),
    lights=[CONSTANT],
    tables={
        "calib": {"views": 2, "seed": 0},
        "calib.target": {"type": "checkerboard", "cols": 4, "rows": 3, "square_mm": 30.0},
        "calib.poses": {"margin_px": 2.0},
    },
)

SWEEP = """\
scene = "scene.toml"
name = "f_{index:03d}"
[set]
"render.spp" = 1
[[axes]]
kind = "grid"
[axes.values]
"camera.position" = [[0, 0, -2], [0, 0, -3]]
"""

SENSOR = """\
name = "test"
pixel_pitch_um = 5.0
qe_curve = "qe.csv"
full_well_e = 20000.0
gain_dn_per_e = 0.2
read_noise_e = 3.0
"""

QE_CSV = "# wavelength_nm, QE\n380,0.2\n550,0.6\n780,0.2\n"
#: Bytes that are no text and no image (not UTF-8 from the second byte on).
BINARY = bytes(range(7, 256)) * 3


def write_png(path: Path) -> None:
    import numpy as np
    from PIL import Image

    Image.fromarray(np.full((4, 8, 3), 128, np.uint8)).save(path)


def write_project(folder: Path) -> None:
    """The valid files every case starts from (see the module docstring)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml").write_text(SCENE)
    (folder / "cal.toml").write_text(CALIB)
    (folder / "sweep.toml").write_text(SWEEP)
    (folder / "sensor.toml").write_text(SENSOR)
    (folder / "qe.csv").write_text(QE_CSV)
    shutil.copy(REPO / "scenes" / "dof_targets.toml", folder / "dof.toml")
    shutil.copy(REPO / "scenes" / "dolly.toml", folder / "dolly.toml")
    write_png(folder / "tex.png")
    for name in ("notimage.png", "notimage.hdr", "qe.bin", "binary.toml"):
        (folder / name).write_bytes(BINARY)
    (folder / "truncated.png").write_bytes((folder / "tex.png").read_bytes()[:40])


def replaced(text: str, old: str, new: str) -> str:
    """``text`` with ``old`` (which must occur exactly once) replaced by ``new``."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


@dataclasses.dataclass(frozen=True)
class Case:
    """One malformed input. ``argv`` is run in the working folder ``cwd/`` next to the project
    folder ``p/`` (paths in it say ``p/...``); ``files`` maps project file names to the text (or
    bytes) they get for this case; ``where`` are the words the one error line must contain."""

    id: str
    argv: tuple
    where: tuple
    files: tuple = ()  # ((name, text or bytes), ...)

    def __str__(self) -> str:
        return self.id


def case(id: str, argv: str | list, *where: str, files: dict | None = None) -> Case:
    """A :class:`Case`; ``argv`` as a string is split on spaces; ``files``: {name: text or bytes}."""
    args = tuple(argv.split(" ") if isinstance(argv, str) else argv)
    return Case(id, args, where, tuple((files or {}).items()))


def tree(root: Path) -> dict:
    """Every file and folder under ``root``: relative path → (size, mtime_ns) or "dir"."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir() and not p.is_symlink():
            out[rel] = "dir"
        else:
            st = p.lstat()
            out[rel] = (st.st_size, st.st_mtime_ns)
    return out


def assert_refused(tmp_path: Path, capsys, monkeypatch, c: Case) -> str:
    """Run ``c`` and assert the bad-input contract (module docstring); returns the error line."""
    project = tmp_path / "p"
    write_project(project)
    for name, content in c.files:
        target = project / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            target.write_bytes(content)
        else:
            target.write_text(content)
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = ["../" + a if a == "p" or a.startswith("p/") else a for a in c.argv]
    before = tree(tmp_path)
    capsys.readouterr()
    rc = main(argv)
    captured = capsys.readouterr()
    after = tree(tmp_path)
    err = captured.err
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, f"exit status {rc}, stderr:\n{err}"
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"{len(lines)} lines on stderr:\n{err}"
    assert captured.out == "", f"stdout: {captured.out!r}"
    line = lines[0]
    for word in c.where:
        assert word in line, f"{word!r} not in the error line: {line}"
    created = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k])
    assert not (created or removed or changed), f"files created {created}, removed {removed}, changed {changed}"
    return line
