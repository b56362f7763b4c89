"""A batch with its files written on the writer thread (lenssim.frame.writer) vs on the rendering thread.

The same sweep (``--frames`` moved cameras of scenes/checkerboard.toml at ``--size`` and
``--spp``, EXR zip + PNG + JSON per frame) is rendered by ``lenssim batch``'s inline engine
``--repeat`` times each way, interleaved (thread, no thread, thread, …), into fresh folders.
Prints the wall time of each run, the ratio no-thread / thread per pair (> 1: the thread saves
time) with its range, and checks that both ways wrote the same bytes.

    .venv/bin/python benchmarks/bench_write_thread.py [--frames 8] [--size 1280x960] [--spp 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from lenssim.rendering import engine

engine.configure_llvm()

ROOT = Path(__file__).resolve().parents[1]


def sweep_text(frames: int, w: int, h: int, spp: int) -> str:
    xs = [round(-0.1 + 0.2 * i / max(1, frames - 1), 4) for i in range(frames)]
    positions = ", ".join(f"[{x}, 0.1, -0.75]" for x in xs)
    return f"""
scene = "{ROOT / "scenes" / "checkerboard.toml"}"
name = "f_{{index:03d}}"
[set]
"render.spp" = {spp}
"camera.resolution" = [{w}, {h}]
"camera.fx_px" = {820.0 * w / 640}
"camera.fy_px" = {812.5 * w / 640}
"camera.principal_point_px" = [{w / 2 - 0.5}, {h / 2 - 0.5}]
[[axes]]
kind = "zip"
[axes.values]
"camera.position" = [{positions}]
"""


def digests(folder: Path) -> dict:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.suffix in (".exr", ".png", ".json") and p.name != "batch.json"
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--size", default="1280x960")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    from lenssim.batch import engine as batch_engine
    from lenssim.batch import worker

    tmp = Path(tempfile.mkdtemp(prefix="lenssim_bench_write_thread_"))
    sweep = tmp / "sweep.toml"
    sweep.write_text(sweep_text(args.frames, w, h, args.spp))
    times = {"thread": [], "no thread": []}
    ref = None
    try:
        for k in range(args.repeat):
            for way in ("thread", "no thread"):
                out = tmp / f"out_{k}_{way.replace(' ', '_')}"
                os.environ[worker.WRITE_THREAD_ENV] = "1" if way == "thread" else "0"
                t0 = time.perf_counter()
                res = batch_engine.run_batch(sweep, out, progress="none", stream=open(os.devnull, "w"))
                times[way].append(time.perf_counter() - t0)
                assert res.exit_code == 0, res
                d = digests(out)
                ref = ref or d
                assert d == ref, f"{way}: the files differ from the first run's"
                shutil.rmtree(out)
                print(
                    f"round {k + 1} {way:>9}: {times[way][-1]:.2f} s ({times[way][-1] / args.frames:.3f} s/frame)",
                    flush=True,
                )
    finally:
        os.environ.pop(worker.WRITE_THREAD_ENV, None)
        shutil.rmtree(tmp, ignore_errors=True)
    ratios = [b / a for a, b in zip(times["thread"], times["no thread"], strict=True)]
    print(f"{args.frames} frames {w}×{h} {args.spp} spp, EXR zip + PNG + JSON, cores: {os.cpu_count()}")
    print(
        f"no thread / thread: median {statistics.median(ratios):.3f}× (range {min(ratios):.3f}–{max(ratios):.3f}, "
        f"{len(ratios)} interleaved pairs); same bytes both ways"
    )


if __name__ == "__main__":
    main()
