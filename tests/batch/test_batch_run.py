"""A batch in one process: outputs, manifest, failed frames, resume and repair."""

import json
import os
import textwrap

import pytest
from batch_helpers import digest, manifest_lines, output_digests, write_sweep

from lenssim.batch import manifest
from lenssim.cli import main


def run(*args):
    return main(["batch", *map(str, args), "--progress", "none", "--quiet"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    from lenssim.batch import worker

    worker._RENDERERS.clear()  # a fresh loaded scene: its frame counter starts at 1 whatever ran before
    folder = tmp_path_factory.mktemp("ref")
    sweep_file = write_sweep(folder / "in")
    out = folder / "out"
    assert run(sweep_file, "-o", out) == 0
    return sweep_file, out


def test_outputs_and_manifest(reference):
    sweep_file, out = reference
    lines = manifest_lines(out)
    assert sorted(r["index"] for r in lines) == list(range(12))
    for rec in lines:
        assert rec["status"] == "ok" and rec["error"] is None and rec["wall_time_s"] > 0
        assert [f["path"] for f in rec["files"]] == [f"{rec['name']}.{e}" for e in ("exr", "png", "json")]
        for f in rec["files"]:
            assert (out / f["path"]).stat().st_size == f["bytes"]
            assert digest(out / f["path"]) == f["sha256"]
        truth = json.loads((out / f"{rec['name']}.json").read_text())
        assert "wall_time_s" not in truth["render"]  # timing lives in the manifest
        assert truth["batch"]["params"] == rec["params"]
        assert truth["render"]["seed"] == rec["params"]["render.seed"] and truth["render"]["spp"] == 2
        assert truth["camera"]["K"][0][0] == rec["params"]["camera.fx_px"]
    assert not [p for p in out.iterdir() if p.name.startswith(".lenssim-tmp")]
    info = json.loads((out / "batch.json").read_text())
    assert info["frames"] == 12


def test_one_load_for_the_whole_sweep(reference):
    """Camera moves, focal lengths and a light's intensity (set in place, lenssim.rendering.scene_values)
    all render on one loaded scene: its frame counter goes 1, 2, … 12 in frame order."""
    _, out = reference
    counts = [rec["loaded_scene_frame"] for rec in sorted(manifest_lines(out), key=lambda r: r["index"])]
    assert counts == list(range(1, 13))
    assert len({rec["params"]["lights.1.intensity"] for rec in manifest_lines(out)}) == 2


def test_frames_equal_fresh_renders_of_their_scenes(reference):
    """Each frame's pixels are those of its scene rendered on a freshly loaded scene, bit for bit
    (the in-place updates change nothing else)."""
    import lenssim
    from lenssim.base import exr
    from lenssim.batch import engine, worker
    from lenssim.batch import sweep as sweep_mod
    from lenssim.rendering.renderer import Renderer

    sweep_file, out = reference
    sw = sweep_mod.load(sweep_file)
    base = worker.base_scene(str(sw.scene_path), sw.fixed)
    for f in engine.plan(sw).frames[::5]:
        scene = worker.frame_scene(base, f.task_frame())
        fresh = lenssim.render(scene, renderer=Renderer(scene)).image
        assert exr.read_exr(out / f"{f.name}.exr")[0]["RGB"].tobytes() == fresh.tobytes(), f.name


def test_existing_batch_needs_resume(reference, capsys):
    sweep_file, out = reference
    assert main(["batch", str(sweep_file), "-o", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_resume_repairs_missing_corrupt_and_torn(reference, tmp_path, capsys):
    import shutil

    sweep_file, ref = reference
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    (out / "f_03.exr").unlink()  # missing file
    data = bytearray((out / "f_07.png").read_bytes())
    data[100] ^= 0xFF
    (out / "f_07.png").write_bytes(bytes(data))  # same size, wrong hash
    with open(out / "f_09.json", "ab") as fh:
        fh.write(b" ")  # wrong size
    with open(out / "manifest.jsonl", "ab") as fh:
        fh.write(b'{"index": 5, "status": "ok", "na')  # a torn last line
    (out / ".lenssim-tmp-f_01-abc.exr").write_bytes(b"half")  # a stray temporary file
    before = len(manifest_lines_safe(out))
    assert main(["batch", str(sweep_file), "-o", str(out), "--resume", "--progress", "none"]) == 0
    err = capsys.readouterr().err
    assert "9 frames complete, 3 to render" in err
    lines = manifest_lines(out)  # every line parses again
    assert len(lines) == before + 3
    assert sorted(r["index"] for r in lines[before:]) == [3, 7, 9]
    assert output_digests(out) == output_digests(ref)
    assert not (out / ".lenssim-tmp-f_01-abc.exr").exists()
    # resuming a complete batch renders nothing
    assert run(sweep_file, "-o", out, "--resume") == 0
    assert len(manifest_lines(out)) == before + 3


def manifest_lines_safe(folder):
    return list(manifest.read(folder / "manifest.jsonl").values())


def test_invalid_and_failed_frames_are_recorded_and_the_batch_goes_on(tmp_path):
    text = """
    scene = "scene.toml"
    name = "g{index}"
    [set]
    "render.spp" = 1
    [[axes]]
    kind = "zip"
    [axes.values]
    "camera.fx_px" = [80.0, -5.0, 90.0]
    """
    sweep_file = write_sweep(tmp_path / "in", text)
    out = tmp_path / "out"
    assert run(sweep_file, "-o", out) == 1
    recs = {r["index"]: r for r in manifest_lines(out)}
    assert recs[0]["status"] == recs[2]["status"] == "ok"
    assert recs[1]["status"] == "error" and "camera.fx_px" in recs[1]["error"]
    assert recs[1]["error_kind"] == "invalid parameters"
    assert not (out / "g1.exr").exists() and (out / "g2.exr").exists()
    assert run(sweep_file, "-o", out, "--resume") == 1  # still invalid: still exit 1


def test_changed_sweep_refuses_resume(reference, tmp_path):
    import shutil

    sweep_file, ref = reference
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    other = write_sweep(tmp_path / "in2", sweep_file.read_text().replace("70.0", "71.0"))
    assert main(["batch", str(other), "-o", str(out), "--resume"]) == 2


def test_process_pool_gives_the_same_bytes(reference, tmp_path):
    """Frames rendered in other processes (2 workers, 1 Dr.Jit thread each) are byte-identical."""
    sweep_file, ref = reference
    out = tmp_path / "pool"
    assert run(sweep_file, "-o", out, "--workers", "2", "--chunk", "3") == 0
    assert output_digests(out) == output_digests(ref)
    workers = {r["worker"] for r in manifest_lines(out)}
    assert len(workers) == 2 and all(str(os.getpid()) not in w for w in workers)


def test_python_api_with_a_sweep_built_in_code(tmp_path):
    """Tools (calibration sets, DOF studies) can hand run_batch a Sweep made from a dict."""
    from lenssim.batch import run_batch, sweep

    write_sweep(tmp_path / "in")
    sw = sweep.from_dict(
        {
            "scene": "scene.toml",
            "name": "pose_{index}",
            "set": {"render.spp": 1},
            "axes": [{"kind": "zip", "values": {"camera.position": [[0, 0, -0.8], [0.1, 0, -0.8]]}}],
        },
        source="calib-poses",
        base_dir=tmp_path / "in",
    )
    res = run_batch(sw, tmp_path / "out", progress="none")
    assert res.exit_code == 0 and res.ok == 2
    assert (tmp_path / "out" / "pose_1.exr").exists()
    assert run_batch(sw, tmp_path / "out", progress="none", resume=True).rendered == 0


def test_a_second_batch_on_the_same_folder_is_refused(reference, tmp_path, capsys):
    from lenssim.batch.manifest import Manifest

    sweep_file, _ = reference
    out = tmp_path / "out"
    with Manifest(out / "manifest.jsonl"):
        assert main(["batch", str(sweep_file), "-o", str(out), "--resume", "--progress", "none"]) == 2
    assert "another lenssim batch" in capsys.readouterr().err


def test_sweep_chooses_the_files_and_the_exr_codec(reference, tmp_path):
    """``render.outputs`` / ``render.exr_compression`` in [set]: only the EXR, htj2k-coded, holding
    the same pixels as the reference batch's zip-coded EXR; the manifest lists what was written."""
    import OpenEXR
    from batch_helpers import SWEEP

    from lenssim.base import exr

    _, ref_out = reference
    text = SWEEP.replace(
        '"render.spp" = 2', '"render.spp" = 2\n"render.outputs" = ["exr"]\n"render.exr_compression" = "htj2k"'
    )
    out = tmp_path / "out"
    assert run(write_sweep(tmp_path / "in", text), "-o", out) == 0
    for rec in manifest_lines(out):
        assert [f["path"] for f in rec["files"]] == [f"{rec['name']}.{e}" for e in ("exr", "json")]
        channels, header = exr.read_exr(out / f"{rec['name']}.exr")
        assert header["compression"] == OpenEXR.HTJ2K256_COMPRESSION
        ref = exr.read_exr(ref_out / f"{rec['name']}.exr")[0]["RGB"]
        assert channels["RGB"].tobytes() == ref.tobytes()
    assert not list(out.glob("*.png"))


def test_set_on_the_command_line_fixes_a_key_for_every_frame(reference, tmp_path, capsys):
    sweep_file, _ = reference
    out = tmp_path / "out"
    assert run(sweep_file, "-o", out, "--set", "render.spp=1", "--set", "camera.skew_px=0.5") == 0
    for rec in manifest_lines(out):
        truth = json.loads((out / f"{rec['name']}.json").read_text())
        assert truth["render"]["spp"] == 1 and truth["camera"]["K"][0][1] == 0.5
    assert json.loads((out / "batch.json").read_text())["set"]["render.spp"] == 1
    capsys.readouterr()
    # the same folder with other overrides is another sweep: --resume refuses it, in one line
    assert run(sweep_file, "-o", out, "--resume", "--set", "render.spp=3") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "changed" in err
    # a key the axes vary cannot be fixed
    assert run(sweep_file, "-o", tmp_path / "o2", "--set", "camera.fx_px=75") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "camera.fx_px" in err and "axes" in err
    assert not (tmp_path / "o2").exists()


def test_dry_run_into_a_closed_pipe_ends_quietly(tmp_path):
    """`lenssim batch --dry-run big.toml | head -1`: no traceback when the reader leaves early."""
    import subprocess
    import sys

    from batch_helpers import SWEEP

    text = SWEEP.split("[[axes]]")[0] + textwrap.dedent("""
        [[axes]]
        kind = "random"
        count = 600
        seed = 1
        [axes.values]
        "camera.fx_px" = { dist = "uniform", low = 60.0, high = 90.0 }
        """)
    sweep_file = write_sweep(tmp_path / "in", text)
    proc = subprocess.Popen(
        [sys.executable, "-m", "lenssim", "batch", str(sweep_file), "--dry-run"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    first = proc.stdout.readline()
    proc.stdout.close()  # as `head -1` does
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 141), err
    assert first.split()[0] == b"0" and "Traceback" not in err and "Error" not in err, err
