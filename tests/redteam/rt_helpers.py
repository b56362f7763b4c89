"""Red-team corpus helpers: a small valid project, one refused case, its checks.

Every case runs ``lenssim.cli.main(argv)`` (or ``python -m lenssim``) with the working folder
in a fresh temporary folder, and asserts what the hardening requirement asks of bad input:

- the exit status (2 for bad input, 1 for an output the system refused);
- exactly one non-empty line on stderr, naming the file and the key or flag (``names``);
- no ``Traceback`` and nothing on stdout;
- no file created, changed or removed anywhere under the test's temporary root (the project,
  the working folder, the output folder and an ``outside/`` folder that symlinks point at).

Placeholders in argv: ``{P}`` the project folder, ``{O}`` the output folder (not yet there),
``{X}`` the ``outside/`` folder, ``{C}`` the working folder.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import stat
import struct
import subprocess
import sys
import textwrap
import zlib
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# -- the valid project -------------------------------------------------------------------------
#: The default tables of the valid scene; a case replaces one table's keys (None drops a key).
RENDER = {"spp": "1"}
CAMERA = {"resolution": "[8, 6]", "fx_px": "10.0", "position": "[0.0, 0.0, -2.0]", "look_at": "[0.0, 0.0, 0.0]"}
OBJECT = {"type": '"sphere"', "radius": "0.5"}
LIGHT = {"type": '"constant"', "radiance": "1.0"}

SENSOR_TOML = textwrap.dedent("""\
    name = "tiny"
    pixel_pitch_um = 5.0
    full_well_e = 10000.0
    gain_dn_per_e = 0.1
    qe_curve = "qe.csv"
    bit_depth = 12
    [ptc]
    width = 8
    height = 8
    levels = 5
    spatial_frames = 2
    """)
QE_CSV = "wavelength_nm,qe\n300,0.2\n550,0.6\n1100,0.1\n"
SWEEP_TOML = textwrap.dedent("""\
    scene = "scene.toml"
    name = "f_{index:02d}"
    [[axes]]
    kind = "grid"
    [axes.values]
    "render.seed" = [0, 1]
    """)
BASE_XML = '<scene version="3.0.0">\n  <shape type="sphere"/>\n</scene>\n'
OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def table(header: str, defaults: dict, **changes) -> str:
    """``[header]`` (or ``[[header]]``) with ``defaults`` updated by ``changes`` (None: left out).
    Values are TOML literal text."""
    d = {**defaults, **changes}
    body = "".join(f"{_key(k)} = {v}\n" for k, v in d.items() if v is not None)
    return f"{header}\n{body}"


def _key(k: str) -> str:
    import re

    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else '"' + k.replace("\\", "\\\\").replace('"', '\\"') + '"'


def scene_text(
    top: str = "",
    render: str | None = None,
    camera: str | None = None,
    objects: str | None = None,
    lights: str | None = None,
    extra: str = "",
) -> str:
    """The valid scene with some parts replaced (each part is TOML text)."""
    parts = [
        top,
        table("[render]", RENDER) if render is None else render,
        table("[camera]", CAMERA) if camera is None else camera,
        table("[[objects]]", OBJECT) if objects is None else objects,
        table("[[lights]]", LIGHT) if lights is None else lights,
        extra,
    ]
    return "\n".join(p for p in parts if p)


def cam(**changes) -> str:
    return table("[camera]", CAMERA, **changes)


def obj(**changes) -> str:
    return table("[[objects]]", OBJECT, **changes)


def light(**changes) -> str:
    return table("[[lights]]", LIGHT, **changes)


def ren(**changes) -> str:
    return table("[render]", RENDER, **changes)


CALIB_TOML = scene_text(
    camera=table("[camera]", CAMERA, resolution="[160, 120]", fx_px="150.0"),
    objects="",
    extra="[calib]\nviews = 1\n[calib.target]\ncols = 4\nrows = 3\n",
)


def png_bytes(width: int = 4, height: int = 4, idat: bytes | None = None) -> bytes:
    """A greyscale 8-bit PNG; ``idat`` replaces the compressed pixel data (a header may then claim
    any size)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    if idat is None:
        idat = zlib.compress(b"".join(b"\0" + b"\x80" * width for _ in range(height)))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def pfm_bytes(width: int = 2, height: int = 2) -> bytes:
    return f"PF\n{width} {height}\n-1.0\n".encode() + struct.pack(
        f"<{3 * width * height}f", *[0.5] * (3 * width * height)
    )


def make_project(root: Path) -> Path:
    """A valid project under ``root/proj``: scene, mesh, texture, envmap, sensor, QE curve,
    sweep, base XML and a calibration scene."""
    p = root / "proj"
    p.mkdir()
    (p / "scene.toml").write_text(scene_text())
    (p / "mesh.obj").write_text(OBJ)
    (p / "tex.png").write_bytes(png_bytes())
    (p / "env.pfm").write_bytes(pfm_bytes())
    (p / "sensor.toml").write_text(SENSOR_TOML)
    (p / "qe.csv").write_text(QE_CSV)
    (p / "sweep.toml").write_text(SWEEP_TOML)
    (p / "base.xml").write_text(BASE_XML)
    (p / "calib.toml").write_text(CALIB_TOML)
    return p


# -- running -----------------------------------------------------------------------------------
@dataclasses.dataclass
class Result:
    code: int
    out: str
    err: str


def snapshot(root: Path) -> dict:
    """Every entry under ``root`` (not following links): kind, size, mtime and content hash."""
    out = {}
    for folder, dirs, files in os.walk(root, followlinks=False):
        for name in dirs + files:
            p = Path(folder) / name
            st = p.lstat()
            rel = str(p.relative_to(root))
            if stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISREG(st.st_mode):
                h = hashlib.sha256(p.read_bytes()).hexdigest() if st.st_size < 1 << 24 else st.st_mtime_ns
                out[rel] = ("file", st.st_size, st.st_mtime_ns, h)
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = ("dir", stat.S_IMODE(st.st_mode))
            else:
                out[rel] = ("other", stat.S_IFMT(st.st_mode))
    return out


def diff(before: dict, after: dict) -> list[str]:
    changes = [f"created {k}" for k in after.keys() - before.keys()]
    changes += [f"removed {k}" for k in before.keys() - after.keys()]
    changes += [f"changed {k}" for k in before.keys() & after.keys() if before[k] != after[k]]
    return sorted(changes)


def expand(argv, places: dict) -> list[str]:
    out = []
    for a in argv:
        for k, v in places.items():
            a = a.replace("{" + k + "}", str(v))
        out.append(a)
    return out


def run_main(argv: list[str], capfd) -> Result:
    from lenssim.cli import main

    capfd.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # main must return, not exit; report it like the process would
        code = exc.code if isinstance(exc.code, int) else 1
        print(f"(SystemExit escaped main: {exc.code!r})", file=sys.stderr)
    except BaseException:  # a traceback: what the user would see
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    cap = capfd.readouterr()
    return Result(code, cap.out, cap.err)


def run_process(argv: list[str], cwd: Path, timeout: float = 60, stdin=None) -> Result:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    try:
        p = subprocess.run(
            [sys.executable, "-m", "lenssim", *argv],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
            stdin=stdin if stdin is not None else subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return Result(-1, "", f"(timed out after {timeout} s)\n")
    return Result(p.returncode, p.stdout, p.stderr)


@dataclasses.dataclass
class Case:
    """One malformed input. ``setup(proj, root)`` writes or changes files before the run;
    ``names``: texts the error line must hold (the file and the key or flag)."""

    id: str
    argv: list
    names: tuple = ()
    setup: Callable | None = None
    code: int = 2
    process: bool = False
    timeout: float = 60.0

    def __post_init__(self):
        if isinstance(self.names, str):
            self.names = (self.names,)


def params(cases):
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids)), "duplicate case ids"
    return pytest.mark.parametrize("case", cases, ids=ids)


def check_case(case: Case, tmp_path: Path, capfd, monkeypatch) -> Result:
    """Run ``case`` and assert it was refused cleanly (see the module notes)."""
    root = tmp_path
    proj = make_project(root)
    outside = root / "outside"
    outside.mkdir()
    (outside / "victim.txt").write_text("do not touch\n")
    cwd = root / "cwd"
    cwd.mkdir()
    places = {"P": proj, "O": root / "out", "X": outside, "C": cwd}
    if case.setup is not None:
        case.setup(proj, root)
    argv = expand(case.argv, places)
    before = snapshot(root)
    monkeypatch.chdir(cwd)
    res = run_process(argv, cwd, case.timeout) if case.process else run_main(argv, capfd)
    after = snapshot(root)
    lines = [line for line in res.err.splitlines() if line.strip()]
    shown = res.err if len(res.err) < 3000 else res.err[:600] + "\n[...]\n" + res.err[-1500:]
    report = f"argv={argv}\nexit {res.code}\nstderr:\n{shown}\nstdout:\n{res.out[:2000]}"
    assert "Traceback" not in res.err, report
    assert res.code == case.code, report
    assert len(lines) == 1, report
    for name in case.names:
        assert expand([name], places)[0] in lines[0], f"{name!r} not named\n{report}"
    assert not res.out.strip(), report
    assert not diff(before, after), f"{diff(before, after)}\n{report}"
    return res


def write(rel: str, data: str | bytes) -> Callable:
    """A setup that writes ``data`` to ``proj/rel`` (parents made)."""

    def setup(proj: Path, root: Path) -> None:
        p = proj / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data)

    return setup


def scene(**parts) -> Callable:
    """A setup that writes ``proj/scene.toml`` from :func:`scene_text` parts."""
    return write("scene.toml", scene_text(**parts))


def steps(*setups) -> Callable:
    def setup(proj: Path, root: Path) -> None:
        for s in setups:
            s(proj, root)

    return setup


RENDER_ARGV = ["render", "{P}/scene.toml", "-o", "{O}"]


# -- folders written by lenssim itself, made once and copied into each case -------------------
_TEMPLATES: dict[str, Path] = {}


def template(kind: str) -> Path:
    """A folder lenssim wrote from the valid project, made once per session: ``"batch"`` (the
    sweep's two frames with manifest.jsonl and batch.json), ``"ptc"`` (an 8x8 photon-transfer
    series) or ``"calib"`` (a 2-view dataset)."""
    if kind not in _TEMPLATES:
        import atexit
        import shutil
        import tempfile

        from lenssim.cli import main

        base = Path(tempfile.mkdtemp(prefix=f"lenssim-redteam-{kind}-"))
        atexit.register(shutil.rmtree, base, True)
        proj = make_project(base)
        out = base / "out"
        argv = {
            "batch": ["batch", str(proj / "sweep.toml"), "-o", str(out), "--progress", "none", "--quiet"],
            "ptc": [
                "sensor",
                "ptc",
                str(proj / "sensor.toml"),
                "-o",
                str(out),
                "--size",
                "8x8",
                "--levels",
                "5",
                "--spatial-frames",
                "2",
            ],
            "calib": [
                "calib",
                "make",
                str(proj / "calib.toml"),
                "-o",
                str(out),
                "--views",
                "2",
                "--quiet",
                "--set",
                "camera.resolution=[320, 240]",
                "--set",
                "camera.fx_px=300.0",
            ],
        }[kind]
        old = os.getcwd()
        os.chdir(base)
        try:
            code = main(argv)
        finally:
            os.chdir(old)
        assert code == 0, f"could not make the {kind} template"
        _TEMPLATES[kind] = out
    return _TEMPLATES[kind]


def copy_of(kind: str, edit: Callable | None = None) -> Callable:
    """A setup that copies a :func:`template` to ``root/out`` and then calls ``edit(out)``."""

    def setup(proj: Path, root: Path) -> None:
        import shutil

        shutil.copytree(template(kind), root / "out", symlinks=True)
        if edit is not None:
            edit(root / "out")

    return setup


def edit_json(rel: str, change: Callable) -> Callable:
    """An ``edit`` for :func:`copy_of`: ``change(data)`` (returns the new data) on ``out/rel``."""
    import json

    def edit(out: Path) -> None:
        p = out / rel
        data = json.loads(p.read_text())
        p.write_text(json.dumps(change(data)))

    return edit


def put(rel: str, data: str | bytes) -> Callable:
    """An ``edit`` for :func:`copy_of`: replace ``out/rel`` by ``data``."""

    def edit(out: Path) -> None:
        p = out / rel
        if p.is_dir() and not p.is_symlink():
            import shutil

            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()
        p.write_bytes(data) if isinstance(data, bytes) else p.write_text(data)

    return edit


def exr_bytes(claim: tuple[int, int] | None = None) -> bytes:
    """A 3x2 float RGB OpenEXR file; ``claim`` = (width, height) rewrites the header's dataWindow
    (and displayWindow) to claim that size while the file keeps its two scanlines."""
    import tempfile

    import numpy as np
    import OpenEXR

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "x.exr"
        OpenEXR.File(
            {"type": OpenEXR.scanlineimage, "compression": OpenEXR.NO_COMPRESSION},
            {"RGB": np.full((2, 3, 3), 0.5, np.float32)},
        ).write(str(path))
        data = bytearray(path.read_bytes())
    if claim is not None:
        for name in (b"dataWindow\0box2i\0", b"displayWindow\0box2i\0"):
            at = data.index(name) + len(name) + 4  # after the attribute's size
            data[at : at + 16] = struct.pack("<iiii", 0, 0, claim[0] - 1, claim[1] - 1)
    return bytes(data)
