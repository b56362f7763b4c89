"""Batch sweeps over a lens system's keys: camera.lens_file × camera.f_number (and focus), on one
loaded scene, resumed byte for byte, each frame's truth naming its lens and stop.

The folders are laid out so that a path resolved against the wrong folder is not found: the
scene in scenes/, its lenses in scenes/optics/, the sweep file in sweeps/, and the batch run
from a third folder. A swept camera.lens_file is resolved as the scene resolves its own keys:
relative to the scene file's folder (not the sweep file's, not the working directory).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from scene_toml import CONSTANT_1, checker_rect, lens_camera, scene_toml

from lenssim.batch import engine, worker
from lenssim.batch import sweep as sweep_mod
from lenssim.cli import main

ROOT = Path(__file__).resolve().parents[2]
LENS_FILES = ("dgauss.50mm.dat", "la1131.zmx")  # a double Gauss (f/2.03 wide open) and a singlet (f/2.18)
F_NUMBERS = (2.8, 5.6)

SCENE = scene_toml(
    {"spp": 4, "seed": 3, "max_depth": 2},
    lens_camera("optics/dgauss.50mm.dat", [32, 24], 200.0, 4.0, 0.75),
    objects=[checker_rect()],
    lights=[CONSTANT_1],
    blank=True,
)

SWEEP = """\
scene = "../scenes/scene.toml"
name = "lens_{{index:02d}}"
[set]
"render.spp" = {spp}
[[axes]]
kind = "grid"
[axes.values]
"camera.lens_file" = {lens_files}
"camera.f_number" = {f_numbers}
"""


def layout(root: Path, lens_files=tuple(f"optics/{f}" for f in LENS_FILES), spp: int = 2) -> Path:
    (root / "scenes" / "optics").mkdir(parents=True)
    (root / "sweeps").mkdir()
    (root / "elsewhere").mkdir()
    for name in LENS_FILES:
        shutil.copy(ROOT / "lenses" / name, root / "scenes" / "optics" / name)
    (root / "scenes" / "scene.toml").write_text(SCENE)
    path = root / "sweeps" / "sweep.toml"
    path.write_text(
        SWEEP.format(spp=spp, lens_files=json.dumps(list(lens_files)), f_numbers=json.dumps(list(F_NUMBERS)))
    )
    return path


def digests(folder: Path) -> dict:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.suffix in (".exr", ".png", ".json") and p.name != "batch.json"
    }


def batch(*args) -> int:
    return main(["batch", *map(str, args), "--progress", "none", "--quiet"])


def forget_loaded_scenes() -> None:
    """As a fresh process would start: no loaded scene, no focused lens in the caches."""
    from lenssim.lenssystem import camera

    worker._RENDERERS.clear()
    worker._BASES.clear()
    camera._focused.cache_clear()


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("lens_batch")
    sweep = layout(root)
    import os

    cwd = os.getcwd()
    os.chdir(root / "elsewhere")  # neither the scene's nor the sweep file's folder
    try:
        forget_loaded_scenes()
        assert batch(sweep, "-o", root / "out") == 0
    finally:
        os.chdir(cwd)
    return root, sweep, root / "out"


def manifest_lines(out: Path) -> list[dict]:
    """The manifest's records in the order they were written."""
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def records(out: Path) -> list[dict]:
    return sorted(manifest_lines(out), key=lambda r: r["index"])


def test_two_lenses_by_two_f_numbers_render_on_one_loaded_scene(rendered):
    """Four frames, lens files varying slowest; the lens is a camera change: the frames count
    1, 2, 3, 4 on one loaded Mitsuba scene."""
    _, _, out = rendered
    recs = records(out)
    assert [r["status"] for r in recs] == ["ok"] * 4
    assert [(r["params"]["camera.lens_file"], r["params"]["camera.f_number"]) for r in recs] == [
        (f"optics/{f}", n) for f in LENS_FILES for n in F_NUMBERS
    ]
    assert [r["loaded_scene_frame"] for r in recs] == [1, 2, 3, 4]


def test_each_frame_s_truth_names_its_lens_file_and_f_number(rendered):
    _, _, out = rendered
    efl = {}
    for rec in records(out):
        truth = json.loads((out / f"{rec['name']}.json").read_text())
        system = truth["lens"]["system"]
        lens_file, n = rec["params"]["camera.lens_file"], rec["params"]["camera.f_number"]
        assert system["prescription"]["source"] == lens_file
        assert system["state"]["f_number"] == pytest.approx(n, rel=1e-12)
        assert truth["camera"]["physical"]["f_number"] == pytest.approx(n, rel=1e-12)
        assert system["paraxial"]["G"]["f_number"] == pytest.approx(n, rel=1e-5)  # paraxial at the set stop
        assert truth["batch"]["params"] == rec["params"]
        efl.setdefault(lens_file, set()).add(round(system["state"]["efl_mm"], 9))
    # each lens keeps its own EFL across its f-numbers; the two lenses differ
    assert all(len(v) == 1 for v in efl.values())
    (a,), (b,) = efl.values()
    assert abs(a - b) > 0.2


def test_resume_renders_the_missing_frames_byte_for_byte(rendered, tmp_path):
    root, sweep, ref = rendered
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    for name in ("lens_01.exr", "lens_02.json"):  # one frame of each lens
        (out / name).unlink()
    forget_loaded_scenes()  # the resumed frames load and focus their lenses afresh
    assert batch(sweep, "-o", out, "--resume") == 0
    assert digests(out) == digests(ref)
    redone = manifest_lines(out)[4:]
    assert sorted(r["index"] for r in redone) == [1, 2]
    assert [r["loaded_scene_frame"] for r in redone] == [1, 2]  # one load for both lenses
    assert batch(sweep, "-o", out, "--resume") == 0  # complete: nothing renders
    assert len(manifest_lines(out)) == 6


def test_lens_file_values_are_relative_to_the_scene_not_the_sweep(tmp_path):
    """A lens next to the sweep file, named as the sweep file's folder would, is not found: the
    frame is invalid and its message names the path it looked for, under the scene's folder."""
    sweep = layout(tmp_path, lens_files=("optics/la1131.zmx", "beside_the_sweep.zmx"))
    shutil.copy(ROOT / "lenses" / "la1131.zmx", tmp_path / "sweeps" / "beside_the_sweep.zmx")
    plan = engine.plan(sweep_mod.load(sweep))
    good, bad = plan.frames[0], plan.frames[2]
    assert good.error is None and good.params["camera.lens_file"] == "optics/la1131.zmx"
    assert bad.params["camera.lens_file"] == "beside_the_sweep.zmx"
    assert "camera.lens_file" in bad.error and str(tmp_path / "scenes" / "beside_the_sweep.zmx") in bad.error


def test_focus_and_f_number_sweep_on_one_lens(tmp_path):
    """camera.focus_distance_m sweeps too: the sensor moves (focus breathing: K changes), the
    frames share the loaded scene."""
    sweep = layout(tmp_path, lens_files=("optics/dgauss.50mm.dat",), spp=1)
    text = sweep.read_text().replace('"camera.f_number" = [2.8, 5.6]', '"camera.focus_distance_m" = [0.5, 0.75, 2.0]')
    sweep.write_text(text)
    forget_loaded_scenes()
    assert batch(sweep, "-o", tmp_path / "out") == 0
    recs = records(tmp_path / "out")
    assert [r["loaded_scene_frame"] for r in recs] == [1, 2, 3]
    sensor, fx = [], []
    for rec in recs:
        truth = json.loads((tmp_path / "out" / f"{rec['name']}.json").read_text())
        assert truth["lens"]["system"]["state"]["focus_distance_mm"] == pytest.approx(
            rec["params"]["camera.focus_distance_m"] * 1e3
        )
        sensor.append(truth["lens"]["system"]["state"]["sensor_z_mm"])
        fx.append(truth["camera"]["K"][0][0])
    assert sensor[0] > sensor[1] > sensor[2] and fx[0] > fx[1] > fx[2]  # nearer focus: sensor farther back
