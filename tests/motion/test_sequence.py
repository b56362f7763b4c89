"""``lenssim sequence``: consecutive frames along a trajectory through the batch engine, the CSV of
times and poses (against each frame's truth and the trajectory itself), resume, the video, and
the bad inputs (one line, exit 2, nothing written).

The scene: a 32×24 pinhole camera turning at 40°/s about the vertical while moving at 0.1 m/s,
a rolling shutter (23 rows × 200 µs = 4.6 ms readout, 5 ms exposure, open_ms = 2): frame k opens
at k/fps + 2 ms, its reference time (the middle of its window) is 4.8 ms later."""

from __future__ import annotations

import itertools
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import lenssim
from lenssim.cli import main

FPS, DURATION, N = 10.0, 0.4, 4
PHASE_MS, READOUT_S, EXPOSURE_S = 2.0, 23 * 200e-6, 5e-3

SCENE = """\
[render]
spp = 1
seed = 3
max_depth = 1

[camera]
model = "pinhole"
resolution = [32, 24]
fx_px = 30.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
{motion}
{shutter}

[[objects]]
name = "seq_test_bar"
type = "rectangle"
position = [0.0, 0.0, 2.0]
rotation_deg = [0.0, 180.0, 0.0]
scale = [0.1, 1.0, 1.0]
emitter = {{ radiance = 2.0 }}

[[lights]]
type = "constant"
radiance = 0.2
"""
MOTION = "[camera.motion]\nangular_velocity_deg_s = [0.0, 40.0, 0.0]\nlinear_velocity_m_s = [0.1, 0.0, 0.0]\n"
ROLLING = (
    f'[camera.shutter]\ntype = "rolling"\nopen_ms = {PHASE_MS}\nexposure_ms = {EXPOSURE_S * 1e3}\n'
    "line_delay_us = 200.0\n"
)
GLOBAL = '[camera.shutter]\ntype = "global"\nexposure_ms = 5.0\n'


def write_scene(folder: Path, motion: str = MOTION, shutter: str = ROLLING, name: str = "pan.toml") -> Path:
    path = folder / name
    path.write_text(SCENE.format(motion=motion, shutter=shutter))
    return path


def forget_loaded_scenes() -> None:
    """As a fresh process would start: no loaded scene in the batch worker's caches."""
    from lenssim.batch import worker

    worker._RENDERERS.clear()
    worker._BASES.clear()


def args_for(scene: Path, out: Path, *extra: str) -> list[str]:
    return [
        "sequence",
        str(scene),
        "--fps",
        f"{FPS:g}",
        "--duration",
        f"{DURATION:g}",
        "-o",
        str(out),
        "--spp",
        "2",
        "--progress",
        "none",
        "--quiet",
        *extra,
    ]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("sequence")
    scene = write_scene(root)
    forget_loaded_scenes()
    assert main(args_for(scene, root / "out", "--format", "gif")) == 0
    return scene, root / "out"


def read_rows(path: Path) -> list[dict]:
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def truth_of(out: Path, name: str) -> dict:
    return json.loads((out / f"{name}.json").read_text())


def records(out: Path) -> list[dict]:
    lines = [json.loads(s) for s in (out / "manifest.jsonl").read_text().splitlines()]
    return sorted(lines, key=lambda r: r["index"])


def file_bytes(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name != "manifest.jsonl"}


# -- files, CSV and truth ---------------------------------------------------------------------
def test_the_frames_csvs_and_video_are_written(rendered):
    _, out = rendered
    frames = {f"seq_{k:05d}{s}" for k in range(N) for s in (".exr", ".png", ".json")}
    assert {p.name for p in out.iterdir()} == frames | {
        "manifest.jsonl",
        "batch.json",
        "sequence_sweep.toml",
        "sequence.csv",
        "sequence_trajectory.csv",
        "sequence.gif",
    }
    from PIL import Image

    with Image.open(out / "sequence.gif") as gif:
        assert (gif.n_frames, gif.size) == (N, (32, 24))
        assert gif.info["duration"] == round(1000 / FPS)
    assert [r["status"] for r in records(out)] == ["ok"] * N


def test_csv_times_and_poses_are_each_frame_s_truth_and_the_trajectory(rendered):
    scene_path, out = rendered
    rows = read_rows(out / "sequence.csv")
    assert list(rows[0]) == ["frame", "file", "t_open_s", "t_reference_s", "px", "py", "pz", "qw", "qx", "qy", "qz"]
    assert [r["frame"] for r in rows] == [f"seq_{k:05d}" for k in range(N)]
    assert [r["file"] for r in rows] == [f"seq_{k:05d}.png" for k in range(N)]
    motion = lenssim.load(scene_path).camera.motion
    quaternions = []
    for k, row in enumerate(rows):
        truth = truth_of(out, row["frame"])
        shutter = truth["exposure"]["shutter"]
        t_open, t_ref = float(row["t_open_s"]), float(row["t_reference_s"])
        assert t_open == shutter["open_s"] == (k * 1000.0 / FPS + PHASE_MS) * 1e-3
        assert t_ref == shutter["reference_time_s"]
        assert t_ref == pytest.approx(t_open + 0.5 * (READOUT_S + EXPOSURE_S), abs=1e-15)
        q = np.array([float(row[c]) for c in ("qw", "qx", "qy", "qz")])
        centre = np.array([float(row[c]) for c in ("px", "py", "pz")])
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
        R_world_from_camera = Rotation.from_quat(q, scalar_first=True).as_matrix()
        assert np.abs(R_world_from_camera - np.asarray(truth["camera"]["R"]).T).max() < 1e-15
        assert centre.tolist() == truth["camera"]["camera_centre_world"]  # repr: read back exactly
        R_traj, c_traj = motion.pose(np.array([t_ref]))
        assert np.abs(R_world_from_camera - R_traj[0]).max() < 1e-15
        assert np.abs(centre - c_traj[0]).max() < 1e-15
        quaternions.append(q)
    # the camera turned 40°/s × 0.1 s and moved 0.1 m/s × 0.1 s between frames
    step = (
        Rotation.from_quat(quaternions[1], scalar_first=True)
        * Rotation.from_quat(quaternions[0], scalar_first=True).inv()
    )
    assert step.as_rotvec() == pytest.approx([0.0, math.radians(4.0), 0.0], abs=1e-14)
    assert float(rows[1]["px"]) - float(rows[0]["px"]) == pytest.approx(0.01, abs=1e-15)
    assert all(np.dot(a, b) > 0 for a, b in itertools.pairwise(quaternions))  # signs continuous


def test_the_trajectory_csv_reads_back_as_the_frames_poses(rendered):
    from lenssim.motion.trajectory import read_trajectory_csv

    _, out = rendered
    rows = read_rows(out / "sequence.csv")
    trajectory = read_trajectory_csv(out / "sequence_trajectory.csv")
    times = np.array([float(r["t_reference_s"]) for r in rows])
    assert trajectory.times_s.tolist() == times.tolist()
    R_wc, centres = trajectory.pose(times)
    for row, R, c in zip(rows, R_wc, centres, strict=True):
        truth = truth_of(out, row["frame"])["camera"]
        assert np.abs(R - np.asarray(truth["R"]).T).max() < 1e-15
        assert c.tolist() == truth["camera_centre_world"]


def test_the_frames_render_on_one_loaded_scene_and_differ_in_the_shutter_opening_only(rendered):
    _, out = rendered
    recs = records(out)
    assert [r["loaded_scene_frame"] for r in recs] == list(range(1, N + 1))
    assert [r["params"] for r in recs] == [
        {"camera.shutter.open_ms": k * 1000.0 / FPS + PHASE_MS, "render.seed": 3 + k} for k in range(N)
    ]
    images = [np.asarray(__import__("PIL.Image").Image.open(out / f"seq_{k:05d}.png")) for k in range(N)]
    assert not np.array_equal(images[0], images[1])  # the camera moved


def test_moving_the_shutter_opening_compiles_no_kernel(rendered, tmp_path):
    """The batch engine's own path (worker.render_chunk): after frame 0, frames 1 and 2 (other
    opening times, so other pose tables) launch only cached kernels, on the same loaded scene."""
    import drjit as dr

    from lenssim.batch import engine, worker
    from lenssim.batch import sweep as sweep_mod

    _, out = rendered
    sweep = sweep_mod.load(out / "sequence_sweep.toml")
    frames = [f.task_frame() for f in engine.plan(sweep).frames]

    def task(chunk):
        return {"scene": str(sweep.scene_path), "fixed": sweep.fixed, "out_dir": str(tmp_path), "frames": chunk}

    forget_loaded_scenes()
    assert [r["status"] for r in worker.render_chunk(task(frames[:1]))] == ["ok"]
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    try:
        recs = worker.render_chunk(task(frames[1:3]), overlap=False)
        history = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert [r["loaded_scene_frame"] for r in recs] == [2, 3]
    assert [r.loads for r in worker._RENDERERS.values()] == [1]  # one Mitsuba scene, never reloaded
    assert history and all(k["cache_hit"] for k in history), "a new shutter opening compiled a kernel"
    assert (tmp_path / "seq_00002.exr").read_bytes() == (out / "seq_00002.exr").read_bytes()


# -- resume -----------------------------------------------------------------------------------
def test_a_re_run_resumes_and_gives_the_same_bytes(rendered, tmp_path):
    scene, out = rendered
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    before = file_bytes(copy)
    for name in ("seq_00002.exr", "seq_00002.png", "seq_00002.json", "sequence.csv", "sequence.gif"):
        (copy / name).unlink()
    assert main(args_for(scene, copy, "--format", "gif")) == 0  # no --resume: the same sequence resumes
    assert file_bytes(copy) == before
    lines = (copy / "manifest.jsonl").read_text().splitlines()
    assert [json.loads(s)["index"] for s in lines] == [0, 1, 2, 3, 2]  # frame 2 rendered again, alone
    assert main(args_for(scene, copy, "--format", "gif", "--resume")) == 0
    assert file_bytes(copy) == before
    assert len((copy / "manifest.jsonl").read_text().splitlines()) == N + 1  # nothing rendered


def test_another_sequence_into_the_same_folder_is_refused(rendered, tmp_path, capsys):
    scene, out = rendered
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    before = file_bytes(copy)
    argv = args_for(scene, copy, "--format", "gif")
    argv[argv.index("--fps") + 1] = "20"
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another sequence" in err[0]
    assert file_bytes(copy) == before


# -- video ------------------------------------------------------------------------------------
def test_the_mp4_video_has_every_frame(rendered, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v3 as iio
    from PIL import Image

    scene, out = rendered
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    assert main(args_for(scene, copy, "--format", "mp4")) == 0  # the same sweep: nothing renders
    assert len((copy / "manifest.jsonl").read_text().splitlines()) == N
    video = iio.imread(copy / "sequence.mp4", plugin="FFMPEG")
    assert video.shape == (N, 24, 32, 3)
    first = np.asarray(Image.open(copy / "seq_00000.png").convert("RGB"), np.float64)
    assert np.abs(video[0] - first).mean() < 12.0  # H.264 (yuv420p) is lossy


def test_a_missing_video_extra_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    scene = write_scene(tmp_path)
    assert main(args_for(scene, tmp_path / "out", "--format", "mp4")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--format mp4" in err[0] and "lenssim[video]" in err[0]
    assert not (tmp_path / "out").exists()


# -- a static camera --------------------------------------------------------------------------
def test_a_static_camera_gives_a_static_sequence(tmp_path):
    scene = write_scene(tmp_path, motion="", shutter=GLOBAL)
    out = tmp_path / "out"
    assert (
        main(
            [
                "sequence",
                str(scene),
                "--fps",
                "25",
                "--duration",
                "0.08",
                "-o",
                str(out),
                "--spp",
                "1",
                "--format",
                "none",
                "--quiet",
            ]
        )
        == 0
    )
    rows = read_rows(out / "sequence.csv")
    assert [float(r["t_open_s"]) for r in rows] == [k * 1000.0 / 25 * 1e-3 for k in range(2)]
    assert [float(r["t_reference_s"]) for r in rows] == pytest.approx([k * 0.04 + 0.0025 for k in range(2)], abs=1e-15)
    R0 = lenssim.load(scene).camera.rotation
    for r in rows:
        q = [float(r[c]) for c in ("qw", "qx", "qy", "qz")]
        assert np.abs(Rotation.from_quat(q, scalar_first=True).as_matrix() - R0.T).max() < 1e-15
        assert [float(r[c]) for c in ("px", "py", "pz")] == [0.0, 0.0, 0.0]
    assert sorted(p.name for p in out.glob("sequence*")) == [
        "sequence.csv",
        "sequence_sweep.toml",
        "sequence_trajectory.csv",
    ]  # no video


# -- bad input --------------------------------------------------------------------------------
BAD = [
    # (id, scene: motion, shutter, flags replacing --fps/--duration, words the line must hold)
    ("no shutter", "", "", ["--fps", "10", "--duration", "0.4"], ["camera.shutter", "needs [camera.shutter]"]),
    (
        "readout + exposure > period",
        MOTION,
        ROLLING,
        ["--fps", "200", "--duration", "0.02"],
        ["camera.shutter", "--fps 200", "longer than the frame period", "9.6 ms", "5 ms"],
    ),
    ("fps 0", MOTION, ROLLING, ["--fps", "0", "--duration", "1"], ["--fps", "> 0"]),
    ("fps negative", MOTION, ROLLING, ["--fps", "-10", "--duration", "1"], ["--fps", "> 0"]),
    ("fps nan", MOTION, ROLLING, ["--fps", "nan", "--duration", "1"], ["--fps", "finite"]),
    ("fps inf", MOTION, ROLLING, ["--fps", "inf", "--duration", "1"], ["--fps", "finite"]),
    ("duration 0", MOTION, ROLLING, ["--fps", "10", "--duration", "0"], ["--duration", "> 0"]),
    ("duration negative", MOTION, ROLLING, ["--fps", "10", "--duration", "-1"], ["--duration", "> 0"]),
    ("duration inf", MOTION, ROLLING, ["--fps", "10", "--duration", "inf"], ["--duration", "finite"]),
    ("too many frames", MOTION, ROLLING, ["--fps", "10", "--duration", "10000.1"], ["--duration", "100000"]),
    ("no frame", MOTION, ROLLING, ["--fps", "10", "--duration", "0.04"], ["--duration", "makes no frame"]),
    (
        "resume nothing",
        MOTION,
        ROLLING,
        ["--fps", "10", "--duration", "0.4", "--resume"],
        ["--resume", "holds no sequence"],
    ),
    ("workers 0", MOTION, ROLLING, ["--fps", "10", "--duration", "0.4", "--workers", "0"], ["--workers"]),
    (
        "bad set",
        MOTION,
        ROLLING,
        ["--fps", "10", "--duration", "0.4", "--set", "camera.shutter.exposure_ms=-1"],
        ["camera.shutter.exposure_ms"],
    ),
]


@pytest.mark.parametrize("motion, shutter, flags, words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, monkeypatch, capsys, motion, shutter, flags, words):
    scene = write_scene(tmp_path, motion=motion, shutter=shutter)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert main(["sequence", str(scene), *flags, "-o", str(out), "--format", "gif"]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lenssim: error: "), captured.err
    for word in words:
        assert word in err[0], (word, err[0])
    assert "Traceback" not in captured.err and captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pan.toml"]  # no -o folder, no renders/


def test_an_output_folder_under_a_regular_file_is_one_line_exit_1_before_rendering(tmp_path, monkeypatch, capsys):
    def boom(*args, **kwargs):
        raise AssertionError("rendered before the output folder was checked")

    monkeypatch.setattr("lenssim.rendering.renderer.Renderer.__init__", boom)
    scene = write_scene(tmp_path)
    (tmp_path / "file.txt").write_text("not a folder\n")
    out = tmp_path / "file.txt" / "out"
    assert main(args_for(scene, out, "--format", "gif")) == 1
    assert capsys.readouterr().err.strip().splitlines() == [f"lenssim: error: {out}: Not a directory"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "pan.toml"]


def test_a_missing_fps_or_scene_is_one_line(tmp_path, capsys):
    assert main(["sequence", str(write_scene(tmp_path)), "--duration", "1"]) == 2
    assert "--fps" in capsys.readouterr().err
    assert main(["sequence", str(tmp_path / "missing.toml"), "--fps", "10", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.toml: file not found" in err[0]


def test_default_folder_is_renders_scene_name_seq(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene = write_scene(tmp_path, name="walk.toml")
    assert (
        main(["sequence", str(scene), "--fps", "10", "--duration", "0.1", "--spp", "1", "--format", "none", "--quiet"])
        == 0
    )
    assert (tmp_path / "renders" / "walk_seq" / "sequence.csv").is_file()


def test_help_shows_the_example(capsys):
    assert main(["sequence", "--help"]) == 0
    out = capsys.readouterr().out
    assert "lenssim sequence scenes/sequence_pan.toml --fps 10 --duration 1" in out
    assert "--fps F" in out and "--duration S" in out
