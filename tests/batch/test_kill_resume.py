"""Kill the batch process at random points (SIGKILL, SIGTERM, SIGINT), resume until done:
the outputs are byte-identical to an uninterrupted run and every frame is recorded once."""

import collections
import random
import signal
import subprocess
import sys
import time

from batch_helpers import manifest_lines, output_digests, write_sweep

from lenssim.batch import manifest
from lenssim.cli import main

SWEEP = """
scene = "scene.toml"
name = "k_{index:02d}"
[set]
"render.spp" = 4
[[axes]]
kind = "random"
count = 30
seed = 5
[axes.values]
"camera.position" = { dist = "uniform", low = [-0.1, -0.1, -0.8], high = [0.1, 0.1, -0.7] }
"lights.1.intensity" = { dist = "choice", values = [0.1, 0.3] }
"""


N_FRAMES = 30  # enough frames that every kill lands mid-batch even when frames take milliseconds


def start(sweep_file, out):
    cmd = [
        sys.executable,
        "-m",
        "lenssim",
        "batch",
        str(sweep_file),
        "-o",
        str(out),
        "--resume",
        "--progress",
        "plain",
        "--log-interval-s",
        "0.5",
        "--chunk",
        "3",
    ]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def done_lines(out):
    return len(manifest.read(out / "manifest.jsonl"))


def test_kill_at_random_points_then_resume(tmp_path):
    sweep_file = write_sweep(tmp_path / "in", SWEEP)
    ref = tmp_path / "ref"
    assert main(["batch", str(sweep_file), "-o", str(ref), "--progress", "none", "--quiet"]) == 0

    out = tmp_path / "out"
    rng = random.Random(20240607)
    kills = [signal.SIGKILL, signal.SIGTERM, signal.SIGKILL, signal.SIGINT, signal.SIGKILL]
    log = []
    for sig in kills:
        before = done_lines(out) if out.exists() else 0
        if before >= N_FRAMES - 1:
            break
        proc = start(sweep_file, out)
        # SIGKILL may land anywhere, start-up included; SIGTERM/SIGINT once this run has
        # recorded a frame (the batch's handler is installed: it must exit with status 130)
        first = before if sig == signal.SIGKILL else before + 1
        target = rng.randint(first, min(before + 3, N_FRAMES - 1))
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60:
            if (out / "manifest.jsonl").exists() and done_lines(out) >= target:
                break
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.06))  # somewhere inside the next frame
        if proc.poll() is None:
            proc.send_signal(sig)
        rc = proc.wait(timeout=60)
        log.append((sig.name, before, done_lines(out) if out.exists() else 0, rc))
        if sig != signal.SIGKILL and rc != 0:
            assert rc == 130, proc.stderr.read().decode()
    interrupted = [entry for entry in log if entry[3] != 0]
    assert len(interrupted) >= 3, log  # most kills landed mid-batch
    print("kills (signal, frames before, frames after, exit status):", log)

    for _ in range(3):
        proc = start(sweep_file, out)
        err = proc.communicate(timeout=120)[1].decode()
        if proc.returncode == 0:
            break
    assert proc.returncode == 0, err
    assert output_digests(out) == output_digests(ref), log
    assert sorted(output_digests(out)) == sorted(
        f"k_{i:02d}.{e}" for i in range(N_FRAMES) for e in ("exr", "png", "json")
    )
    recs = manifest_lines(out)  # no torn line left behind
    ok = collections.Counter(r["index"] for r in recs if r["status"] == "ok")
    assert ok == {i: 1 for i in range(N_FRAMES)}, (ok, log)  # each frame rendered (recorded) once
    assert all(r["status"] == "ok" for r in recs)
    assert not [p for p in out.iterdir() if p.name.startswith(".lenssim-tmp")]


def test_a_lost_pool_worker_is_replaced(tmp_path):
    """SIGKILL one of two pool workers mid-batch: a fresh pool finishes the batch, same bytes."""
    psutil = __import__("pytest").importorskip("psutil")
    sweep_file = write_sweep(tmp_path / "in", SWEEP)
    ref = tmp_path / "ref"
    assert main(["batch", str(sweep_file), "-o", str(ref), "--progress", "none", "--quiet"]) == 0
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "lenssim",
        "batch",
        str(sweep_file),
        "-o",
        str(out),
        "--workers",
        "2",
        "--chunk",
        "1",
        "--progress",
        "none",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60 and not ((out / "manifest.jsonl").exists() and done_lines(out) >= 2):
        time.sleep(0.01)
    children = [c for c in psutil.Process(proc.pid).children() if "python" in c.name().lower()]
    workers = [c for c in children if "spawn_main" in " ".join(c.cmdline())]
    assert workers, children
    workers[0].kill()
    err = proc.communicate(timeout=120)[1].decode()
    assert proc.returncode == 0, err
    assert output_digests(out) == output_digests(ref)
    ok = collections.Counter(r["index"] for r in manifest_lines(out) if r["status"] == "ok")
    assert ok == {i: 1 for i in range(N_FRAMES)}


def test_the_handler_does_not_raise_inside_the_import_lock(monkeypatch):
    """SIGINT/SIGTERM while the global import lock is held (a module lock being made or dropped)
    only sets STOP, which ends the batch at the next frame: a KeyboardInterrupt raised there left
    the lock held and the next import hung (1 in ~80 batches signalled during their start)."""
    import _imp

    import pytest

    from lenssim.batch.worker import STOP
    from lenssim.commands.batch import _interrupt

    try:
        STOP.clear()
        monkeypatch.setattr(_imp, "lock_held", lambda: True)
        _interrupt(signal.SIGINT, None)
        assert STOP.is_set()
        STOP.clear()
        monkeypatch.setattr(_imp, "lock_held", lambda: False)
        with pytest.raises(KeyboardInterrupt):
            _interrupt(signal.SIGTERM, None)
        assert STOP.is_set()
    finally:
        STOP.clear()
