"""kill -9 of `lenssim render` and `lenssim batch` at chosen file steps (kill_at.py: just before
creating, fsyncing, renaming or removing a file) and after random delays, then a re-run: the
outputs are complete and byte-identical to an uninterrupted run, and no temporary file is left.

Between kill and re-run the frame's JSON is the commit marker: when it is there, the images
beside it are the ones it describes (the old set or the new one, never a mix).

LENSSIM_FAULTS_LONG=1 kills at every step and after 20 random delays (default: a seeded few).
"""

import json
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from faults_helpers import TMP_PREFIX, assert_same_frame, digest, stable_json, temp_files, write_inputs

from lenssim.batch import manifest
from lenssim.cli import main

LONG = os.environ.get("LENSSIM_FAULTS_LONG") == "1"
KILL_AT = Path(__file__).with_name("kill_at.py")
SIGKILLED = -9


@pytest.fixture
def inputs(tmp_path):
    return write_inputs(tmp_path / "in")


def run_main(*args):
    assert main([str(a) for a in args]) == 0


def killed_at(out: Path, n: int, *args) -> subprocess.CompletedProcess:
    """Run lenssim ARGS under kill_at.py (n = 0: trace only); returns the finished process."""
    trace = out.parent / f"{out.name}.trace.json"
    return subprocess.run(
        [sys.executable, str(KILL_AT), str(out), str(n), str(trace), "--", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def trace_steps(out: Path, *args) -> list[list[str]]:
    proc = killed_at(out, 0, *args)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out.parent / f"{out.name}.trace.json").read_text())


def frame_files(folder: Path, stem: str = "s") -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(stem + "."))


def assert_marker_holds(out: Path, refs: list[Path], stem: str = "s") -> str:
    """If ``stem.json`` is there, the EXR and PNG beside it are the ones of the same reference."""
    if not (out / f"{stem}.json").exists():
        return "no JSON"
    truth = stable_json(out / f"{stem}.json")
    for ref in refs:
        if truth == stable_json(ref / f"{stem}.json"):
            for ext in ("exr", "png"):
                assert digest(out / f"{stem}.{ext}") == digest(ref / f"{stem}.{ext}"), (out, ext)
            return ref.name
    raise AssertionError(f"{out}/{stem}.json is neither reference's")


def test_render_killed_at_file_steps_over_an_older_set(tmp_path, inputs, capsys):
    """The folder already holds a complete set (seed 9); a render of seed 5 is killed just
    before each chosen step of its writing, then run again."""
    scene, _ = inputs
    old, new = tmp_path / "old", tmp_path / "new"
    run_main("render", scene, "-o", old, "--seed", "9", "--quiet")
    run_main("render", scene, "-o", new, "--quiet")
    args = ("render", scene, "--quiet", "-o")
    first = tmp_path / "trace"
    shutil.copytree(old, first)
    steps = trace_steps(first, *args, first)
    assert_same_frame(first, new, "s")
    kinds = [s[0] for s in steps]
    assert kinds.count("replace") == 3 and ["unlink", "s.json"] in steps, steps  # old marker removed first
    assert steps.index(["replace", "s.json"]) == max(i for i, k in enumerate(kinds) if k == "replace")
    critical = [i + 1 for i, s in enumerate(steps) if s[0] in ("replace", "unlink")]
    others = [i + 1 for i in range(len(steps)) if i + 1 not in critical]
    points = range(1, len(steps) + 1) if LONG else sorted(critical + random.Random(7).sample(others, 2))
    seen = []
    for n in points:
        out = tmp_path / f"k{n:02d}"
        shutil.copytree(old, out)
        proc = killed_at(out, n, *args, out)
        assert proc.returncode == SIGKILLED, (n, steps[n - 1], proc.stderr)
        seen.append((n, steps[n - 1][0], assert_marker_holds(out, [old, new])))
        run_main(*args, out)
        assert frame_files(out) == ["s.exr", "s.json", "s.png"] and temp_files(out) == [], (n, steps[n - 1])
        assert_same_frame(out, new, "s")
    print("kill points (step, kind, set seen after the kill):", seen)
    assert {s[2] for s in seen} >= {"old", "no JSON"}  # before the renames, and between them


def test_render_killed_after_random_delays(tmp_path, inputs):
    """SIGKILL at seeded random moments of the write window (from the first temporary image file
    to the end of the process; LENSSIM_FAULTS_LONG also from the folder's creation, render included)."""
    scene, _ = inputs
    args = ("render", scene, "--set", "camera.resolution=[640, 480]", "--quiet", "-o")
    ref = tmp_path / "ref"
    run_main(*args, ref)

    def started(out, anchor):
        """Start the render; return (process, time of the anchor: folder made or first temp image)."""
        proc = subprocess.Popen(
            [sys.executable, "-m", "lenssim", *map(str, args), str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60:
            try:
                names = os.listdir(out)
            except FileNotFoundError:
                names = None
            if names is not None and (
                anchor == "folder" or any(n.startswith(TMP_PREFIX) and "-probe-" not in n for n in names)
            ):
                break
            time.sleep(0.0002)
        return proc, time.monotonic()

    windows = {}
    for anchor in ("temp", "folder"):
        proc, t_anchor = started(tmp_path / f"timing_{anchor}", anchor)
        proc.wait(timeout=60)
        windows[anchor] = time.monotonic() - t_anchor
    rng = random.Random(20261216)
    log = []
    for i in range(20 if LONG else 3):
        anchor = "folder" if LONG and i % 2 else "temp"
        out = tmp_path / f"r{i:02d}"
        proc, _ = started(out, anchor)
        time.sleep(rng.uniform(0.0, windows[anchor]))
        proc.kill()
        rc = proc.wait(timeout=60)
        left = (
            sorted("<temp>" if p.name.startswith(TMP_PREFIX) else p.name for p in out.iterdir())
            if out.exists()
            else None
        )
        log.append((anchor, rc, left))
        assert rc in (SIGKILLED, 0), proc.stderr.read().decode()
        if out.exists():
            assert_marker_holds(out, [ref])
        run_main(*args, out)
        assert frame_files(out) == ["s.exr", "s.json", "s.png"] and temp_files(out) == [], log
        assert_same_frame(out, ref, "s")
    print(f"windows {windows}; (anchor, exit status, folder after the kill):", log)
    assert any(rc == SIGKILLED for _, rc, _ in log), log


def frames_digests(folder):
    return {p.name: digest(p) for p in sorted(folder.iterdir()) if p.name.startswith("f_")}


def assert_batch_complete(out: Path, ref: Path) -> None:
    assert frames_digests(out) == frames_digests(ref)
    lines = [json.loads(s) for s in (out / "manifest.jsonl").read_text().splitlines()]
    ok = [r["index"] for r in lines if r["status"] == "ok"]
    assert sorted(ok) == [0, 1, 2], lines  # each frame recorded once
    assert temp_files(out) == []


def test_batch_killed_at_file_steps_then_resumed(tmp_path, inputs, capsys):
    _, sweep = inputs
    ref = tmp_path / "ref"
    run_main("batch", sweep, "-o", ref, "--progress", "none", "--quiet")
    args = ("batch", sweep, "--resume", "--progress", "none", "--quiet", "-o")
    steps = trace_steps(tmp_path / "trace", *args, tmp_path / "trace")
    assert_batch_complete(tmp_path / "trace", ref)
    start = steps.index(["replace", "batch.json"]) + 2  # from the first step after batch.json
    candidates = list(range(start, len(steps) + 1))
    points = candidates if LONG else sorted(random.Random(11).sample(candidates, 3))
    seen = []
    for n in points:
        out = tmp_path / f"k{n:02d}"
        proc = killed_at(out, n, *args, out)
        assert proc.returncode == SIGKILLED, (n, steps[n - 1], proc.stderr)
        seen.append((n, *steps[n - 1]))
        run_main(*args, out)
        assert_batch_complete(out, ref)
    print("batch kill points (step, kind, file):", seen)


def test_resume_redoes_frames_without_a_complete_recorded_set(tmp_path, inputs, capsys):
    """Done = a manifest line and every file it lists, unchanged. A frame whose JSON (its commit
    marker) is gone, or whose complete set has no line yet, is rendered again."""
    _, sweep = inputs
    ref = tmp_path / "ref"
    run_main("batch", sweep, "-o", ref, "--progress", "none", "--quiet")
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    (out / "f_01.json").unlink()  # images without their JSON
    lines = (out / "manifest.jsonl").read_text().splitlines(keepends=True)
    (out / "manifest.jsonl").write_text("".join(s for s in lines if json.loads(s)["index"] != 2))
    run_main("batch", sweep, "-o", out, "--resume", "--progress", "none")
    assert "1 frames complete, 2 to render" in capsys.readouterr().err
    assert frames_digests(out) == frames_digests(ref)
    assert sorted(manifest.read(out / "manifest.jsonl")) == [0, 1, 2]


def test_a_later_render_removes_only_stale_temps(tmp_path, inputs, capsys):
    """A render removes the temporary files of writers that are gone from its folder (a killed
    render, an older lenssim), never those of a writer still running."""
    from lenssim.base import atomic

    scene, _ = inputs
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    host = atomic._host_tag()
    names = {
        "dead": f"{TMP_PREFIX}p{dead.pid}h{host}-s-abc.exr",
        "live": f"{TMP_PREFIX}p{live.pid}h{host}-s-abc.exr",
        "legacy": f"{TMP_PREFIX}s-abc.png",
    }
    try:
        for name in names.values():
            (out / name).write_bytes(b"partial")
        run_main("render", scene, "-o", out, "--quiet")
        assert temp_files(out) == [names["live"]]
    finally:
        live.kill()
        live.wait()
    run_main("render", scene, "-o", out, "--quiet")
    assert temp_files(out) == [] and frame_files(out) == ["s.exr", "s.json", "s.png"]
