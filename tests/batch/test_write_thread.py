"""Frames written on the writer thread (lenssim.frame.writer) while the next one renders: the same
bytes as writing on the rendering thread, a refused write stops the batch with its usual
one-line error and exit status, resume stays byte-identical; each manifest line holds the
frame's stage timings (lenssim.base.timings), its truth none."""

import errno
import json
import os
import threading

import pytest
from batch_helpers import manifest_lines, output_digests, write_sweep

from lenssim.base.timings import STAGE_KEYS
from lenssim.batch import worker
from lenssim.cli import main
from lenssim.frame import pipeline


def run(*args):
    return main(["batch", *map(str, args), "--progress", "none", "--quiet"])


@pytest.fixture(scope="module")
def unthreaded(tmp_path_factory):
    """The reference: every frame written on the rendering thread (LENSSIM_WRITE_THREAD=0)."""
    folder = tmp_path_factory.mktemp("unthreaded")
    sweep_file = write_sweep(folder / "in")
    out = folder / "out"
    os.environ[worker.WRITE_THREAD_ENV] = "0"
    try:
        assert run(sweep_file, "-o", out) == 0
    finally:
        del os.environ[worker.WRITE_THREAD_ENV]
    return sweep_file, out


def file_hashes(out):
    return {r["index"]: [(f["path"], f["sha256"]) for f in r["files"]] for r in manifest_lines(out)}


def test_writer_thread_gives_the_same_bytes(unthreaded, tmp_path, monkeypatch):
    sweep_file, ref = unthreaded
    writers = set()
    real = worker.write_outputs  # the batch worker's own name for the pipeline's writer

    def spy(*a, **k):
        writers.add(threading.current_thread().name)
        return real(*a, **k)

    monkeypatch.setattr(worker, "write_outputs", spy)
    out = tmp_path / "out"
    assert run(sweep_file, "-o", out) == 0
    assert writers == {"lenssim-write"}  # every frame was written off the rendering thread
    assert output_digests(out) == output_digests(ref)
    assert file_hashes(out) == file_hashes(ref)


def test_a_refused_write_stops_the_batch_then_resume_is_byte_identical(unthreaded, tmp_path, monkeypatch, capsys):
    from lenssim.base.atomic import atomic_path

    sweep_file, ref = unthreaded
    real = pipeline.write_bytes  # the PNG's bytes are encoded ahead, then written by it

    def full_disk(path, data):
        if path.name == "f_05.png":
            with atomic_path(path) as tmp:
                tmp.write_bytes(b"half a png")
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path, data)

    monkeypatch.setattr(pipeline, "write_bytes", full_disk)
    out = tmp_path / "out"
    assert run(sweep_file, "-o", out) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"lenssim: error: {out.resolve() / 'f_05.png'}: No space left on device"], err
    indices = sorted(r["index"] for r in manifest_lines(out))
    assert indices == list(range(5))  # the lines of the frames written before it, none after
    assert not (out / "f_05.exr").exists() and not (out / "f_05.json").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".lenssim-tmp")]
    monkeypatch.setattr(pipeline, "write_bytes", real)
    assert run(sweep_file, "-o", out, "--resume") == 0
    assert output_digests(out) == output_digests(ref)


def test_manifest_lines_hold_the_stage_timings_and_truths_none(unthreaded):
    _, ref = unthreaded
    for rec in manifest_lines(ref):
        t = rec["timings_s"]
        assert set(STAGE_KEYS) <= set(t) and all(v >= 0 for v in t.values()), t
        assert t["write"] > 0 and t["render"] > 0
        # the in-frame laps add up to the frame's render time (load also counts reading its scene)
        assert sum(v for k, v in t.items() if k not in ("load", "write")) <= rec["render_time_s"] + 1e-9
        truth = json.loads((ref / f"{rec['name']}.json").read_text())
        assert "timings_s" not in truth["render"] and "wall_time_s" not in truth["render"]
