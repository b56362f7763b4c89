"""A nearly full disk (a small tmpfs filled to chosen levels): `render` and `batch` stop with one
line naming the file and "No space left on device", exit status 1, no traceback, and leave no
file of the frame under its final name and no temporary file. With space again they finish,
byte-identical to a run that never failed."""

import collections
import json
import re

import pytest
from faults_helpers import (
    assert_one_line_error,
    assert_same_frame,
    digest,
    mounted_tmpfs,
    pages,
    temp_files,
    write_inputs,
)

from lenssim.batch import manifest
from lenssim.cli import main


@pytest.fixture
def inputs(tmp_path):
    return write_inputs(tmp_path / "in")


def render(scene, out, capsys):
    rc = main(["render", str(scene), "-o", str(out), "--quiet"])
    return rc, capsys.readouterr().err


def test_render_on_a_nearly_full_disk(tmp_path, inputs, capsys):
    scene, _ = inputs
    ref = tmp_path / "ref"
    assert render(scene, ref, capsys)[0] == 0
    size = {ext: pages(ref / f"s.{ext}") for ext in ("exr", "png", "json")}
    assert size["exr"] >= 2, size  # so that an EXR can be cut in the middle
    e, p, j = size["exr"], size["png"], size["json"]
    levels = [  # free pages → the file whose write fails (None: the folder's probe)
        (0, None),  # nothing fits
        (e - 1, "s.exr"),  # the EXR is cut
        (e, "s.png"),  # the EXR fits, the PNG does not
        (e + p, "s.json"),  # the PNG fits, the JSON does not
        (e + p + j - 1, "s.json"),  # the JSON is cut (same as above when it is 1 page)
    ]
    with mounted_tmpfs(tmp_path / "mnt", "1m") as fs:
        for i, (free, failing) in enumerate(levels):
            # a folder render creates (then removes) and one that exists before (then stays)
            out = fs.path / "out" if i % 2 == 0 else fs.path
            fs.leave_free(free)
            rc, err = render(scene, out, capsys)
            line = assert_one_line_error(rc, err)
            where = out if failing is None else out / failing
            assert line == f"lenssim: error: {where}: No space left on device", (free, line)
            assert sorted(p.name for p in fs.path.iterdir()) == ["fill.bin"], (free, line)
            assert temp_files(fs.path) == []
        fs.free_all()
        assert render(scene, fs.path / "out", capsys)[0] == 0
        assert sorted(p.name for p in (fs.path / "out").iterdir()) == ["s.exr", "s.json", "s.png"]
        assert_same_frame(fs.path / "out", ref, "s")


def frames_digests(folder):
    return {p.name: digest(p) for p in sorted(folder.iterdir()) if p.name.startswith("f_")}


@pytest.mark.parametrize("where", ["manifest", "frame"])
def test_batch_on_a_full_disk_then_resume(tmp_path, inputs, capsys, where):
    """The disk fills up at frame 0's manifest line (its files fit) or at its EXR: one line, exit 1;
    `--resume` with space again renders the rest, byte-identical to an uninterrupted batch."""
    _, sweep = inputs
    ref = tmp_path / "ref"
    assert main(["batch", str(sweep), "-o", str(ref), "--progress", "none", "--quiet"]) == 0
    capsys.readouterr()
    info = pages(ref / "batch.json")
    frame0 = sum(pages(ref / f"f_00.{ext}") for ext in ("exr", "png", "json"))
    with mounted_tmpfs(tmp_path / "mnt", "1m") as fs:
        out = fs.path / "b"
        fs.leave_free(info + frame0 if where == "manifest" else info)
        rc = main(["batch", str(sweep), "-o", str(out), "--progress", "none", "--quiet"])
        line = assert_one_line_error(rc, capsys.readouterr().err)
        failed = out / ("manifest.jsonl" if where == "manifest" else "f_00.exr")
        assert line == f"lenssim: error: {failed}: No space left on device"
        assert temp_files(fs.path) == []
        assert (out / "manifest.jsonl").read_bytes() == b""  # no torn line
        left = sorted(p.name for p in out.iterdir())
        frame_files = ["f_00.exr", "f_00.json", "f_00.png"] if where == "manifest" else []
        assert left == sorted(["batch.json", "manifest.jsonl", *frame_files])  # complete sets only

        fs.free_all()
        assert main(["batch", str(sweep), "-o", str(out), "--resume", "--progress", "none", "--quiet"]) == 0
        assert "3 to render" in capsys.readouterr().err
        assert frames_digests(out) == frames_digests(ref)
        recs = manifest.read(out / "manifest.jsonl")
        assert sorted(recs) == [0, 1, 2] and all(r["status"] == "ok" for r in recs.values())
        lines = (out / "manifest.jsonl").read_text().splitlines()
        assert collections.Counter(json.loads(s)["index"] for s in lines) == {0: 1, 1: 1, 2: 1}
        assert temp_files(fs.path) == []


def test_batch_pool_worker_on_a_full_disk(tmp_path, inputs, capsys):
    """A pool worker's refused write reaches the coordinator as the same one line, exit 1."""
    _, sweep = inputs
    with mounted_tmpfs(tmp_path / "mnt", "1m") as fs:
        out = fs.path / "b"
        fs.leave_free(1)  # batch.json fits, no frame file does
        rc = main(
            ["batch", str(sweep), "-o", str(out), "--workers", "2", "--chunk", "1", "--progress", "none", "--quiet"]
        )
        line = assert_one_line_error(rc, capsys.readouterr().err)
        assert re.fullmatch(rf"lenssim: error: {re.escape(str(out))}/f_0[012]\.exr: No space left on device", line)
        finals = sorted(p.name for p in out.iterdir() if not p.name.startswith(".lenssim-tmp-"))
        assert finals == ["batch.json", "manifest.jsonl"]  # (a worker stopped mid-write may leave a
        #                                                       temporary file: the next run removes it)
