"""Batch throughput: 50 frames at 640×480 with moved cameras, three ways, side by side.

1. ``lenssim batch`` (this process, inline engine): plan + load once + 50 frames, each written
   (the scene's ``render.outputs``: EXR + PNG by default, + JSON), hashed and recorded in the
   manifest. Reported twice: the whole wall time (plan, load and first compile included) and
   the steady cost per frame (first manifest line to last, over n - 1 frames).
2. Bare ``mi.render`` of each frame on a loaded scene (the same Mitsuba scene dict from
   ``lenssim.rendering.mitsuba_scene.scene_dict`` and the same sensor/film/sampler), pixels copied to
   numpy, nothing written. The scene load and one warm-up render are not timed; timed before
   and after the batch (the machine is shared) and averaged.
3. Separate ``lenssim render`` processes with the same settings (so the same files):
   ``--processes`` of them are timed (default 5) and the mean is extrapolated to 50 frames.

Each ``--spp`` value × each ``--outputs`` choice is one configuration; ``--outputs`` takes
``default`` (the scene's: EXR zip + PNG) or ``FORMATS[:CODEC]``, e.g. ``exr:none``,
``exr,png:htj2k`` or ``png``.

Run: ``.venv/bin/python benchmarks/bench_batch.py [--spp 4 16] [--outputs default exr:htj2k]
[--frames 50] [--processes 5] [--repeat 3]`` (``--repeat``: each configuration that many
times, interleaved; the table shows medians, the range of the batch ratio is printed below).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("DRJIT_NUM_THREADS", str(os.cpu_count() or 2))
from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "checkerboard.toml"
SWEEP = """
scene = "{scene}"
name = "bench_{{index:03d}}"
[set]
"render.spp" = {spp}
"camera.resolution" = [640, 480]
{extra}
[[axes]]
kind = "random"
count = {frames}
seed = 42
[axes.values]
"camera.position" = {{ dist = "uniform", low = [-0.2, -0.15, -0.9], high = [0.2, 0.15, -0.6] }}
"""


def output_sets(choice: str) -> list[str]:
    """``default`` → no override; ``exr,png:htj2k`` → the --set items for it."""
    if choice == "default":
        return []
    formats, _, codec = choice.partition(":")
    sets = ["render.outputs=[" + ", ".join(f'"{f}"' for f in formats.split(",")) + "]"]
    if codec:
        sets.append(f"render.exr_compression={codec}")
    return sets


class Bare:
    """Bare ``mi.render`` of the sweep's frames on one loaded Mitsuba scene."""

    def __init__(self, scenes):
        import mitsuba as mi

        from lenssim.rendering import mitsuba_scene

        base = scenes[0]
        engine.set_variant(base.render.variant, spectral=base.render.spectral)
        self.mi = mi
        self.mi_scene = mi.load_dict(mitsuba_scene.scene_dict(base))
        self.integrator = mi.load_dict(mitsuba_scene.integrator_dict(base.render))

    def run(self, scenes, spp):
        """(seconds of rendering, CPU seconds, first image)."""
        import numpy as np

        from lenssim.rendering import raygen
        from lenssim.rendering.renderer import film_dict, sampler_dict

        mi = self.mi
        cam0 = scenes[0].camera
        sensor = raygen.make_sensor(
            cam0, film_dict(cam0.width, cam0.height), sampler_dict(scenes[0].render.sampler, spp)
        )
        np.array(mi.render(self.mi_scene, sensor=sensor, integrator=self.integrator, spp=spp, seed=0))  # warm-up
        total, first = 0.0, None
        c0 = time.process_time()
        for s in scenes:
            t = time.perf_counter()
            sensor.set_camera(s.camera)
            img = mi.render(self.mi_scene, sensor=sensor, integrator=self.integrator, spp=spp, seed=s.render.seed)
            arr = np.array(img)
            total += time.perf_counter() - t
            first = arr if first is None else first
        return total, time.process_time() - c0, first


def run_config(tmp: Path, spp: int, choice: str, frames: int, processes: int, bare_cache: dict) -> dict:
    import numpy as np

    from lenssim.base import exr, jsonfile
    from lenssim.base.schema import parse_set_items
    from lenssim.batch import engine as batch_engine
    from lenssim.batch import manifest, sweep, worker

    sets = output_sets(choice)
    extra = jsonfile.toml_text(parse_set_items(sets))
    folder = Path(tempfile.mkdtemp(prefix=f"spp{spp}_{choice.replace(',', '+').replace(':', '_')}_", dir=tmp))
    sweep_file = folder / "bench.toml"
    sweep_file.write_text(SWEEP.format(scene=SCENE, spp=spp, frames=frames, extra=extra))
    sw = sweep.load(sweep_file)
    the_plan = batch_engine.plan(sw)
    base = worker.base_scene(str(sw.scene_path), sw.fixed)
    scenes = [worker.frame_scene(base, f.task_frame()) for f in the_plan.frames]
    if "bare" not in bare_cache:
        bare_cache["bare"] = Bare(scenes)
    bare = bare_cache["bare"]

    before, cpu_before, first = bare.run(scenes, spp)

    # the batch engine, from a fresh Renderer: load and first compile are in its wall time.
    # The moment each manifest line is appended gives the steady per-frame cost.
    appended = []
    append = manifest.Manifest.append

    def timed_append(self, record):
        append(self, record)
        appended.append(time.perf_counter())

    manifest.Manifest.append = timed_append
    try:
        worker._RENDERERS.clear()
        t0, c0 = time.perf_counter(), time.process_time()
        res = batch_engine.run_batch(sweep_file, folder / "batch", progress="none")
        batch_wall, batch_cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        manifest.Manifest.append = append
    assert res.exit_code == 0, res
    steady = (appended[-1] - appended[0]) / (len(appended) - 1)
    files = next(iter(manifest.read(folder / "batch" / manifest.MANIFEST).values()))["files"]

    after, cpu_after, _ = bare.run(scenes, spp)
    bare_frame = (before + after) / 2 / frames
    bare_cpu = (cpu_before + cpu_after) / 2 / frames

    import resource

    procs = []
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    for s in scenes[:processes]:
        pos = ",".join(repr(v) for v in s.raw["camera"]["position"])
        cmd = [
            sys.executable,
            "-m",
            "lenssim",
            "render",
            str(SCENE),
            "-o",
            str(folder / "single"),
            "--spp",
            str(spp),
            "--seed",
            str(s.render.seed),
            "--quiet",
            "--set",
            "camera.resolution=[640,480]",
            "--set",
            f"camera.position=[{pos}]",
        ]
        for item in sets:
            cmd += ["--set", item]
        t = time.perf_counter()
        subprocess.run(cmd, check=True)
        procs.append(time.perf_counter() - t)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc_frame = sum(procs) / len(procs)
    proc_cpu = (ru1.ru_utime + ru1.ru_stime - ru0.ru_utime - ru0.ru_stime) / len(procs)

    same = True
    exr0 = folder / "batch" / "bench_000.exr"
    if exr0.exists():
        same = bool(np.array_equal(exr.read_exr(exr0)[0]["RGB"], first))
    return {
        "spp": spp,
        "outputs": choice,
        "files": ", ".join(f"{f['path'].split('.')[-1]} {f['bytes'] / 1e6:.2f} MB" for f in files),
        "bare": bare_frame,
        "bare_before": before / frames,
        "bare_after": after / frames,
        "batch_wall": batch_wall / frames,
        "steady": steady,
        "process": proc_frame,
        "cpu_bare": bare_cpu,
        "cpu_batch": batch_cpu / frames,
        "cpu_process": proc_cpu,
        "first_line_s": appended[0] - t0,
        "bit_identical": same,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, nargs="+", default=[4, 16])
    ap.add_argument(
        "--outputs",
        nargs="+",
        default=["default", "exr:htj2k"],
        help="default, or FORMATS[:CODEC] such as exr:none, exr,png:htj2k, png",
    )
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--processes", type=int, default=5)
    ap.add_argument(
        "--repeat", type=int, default=1, help="run every configuration this many times, interleaved; report the medians"
    )
    args = ap.parse_args(argv)
    import statistics

    import mitsuba as mi

    tmp = Path(tempfile.mkdtemp(prefix="lenssim-bench-batch-"))
    cache: dict = {}
    runs: dict = {}
    for _ in range(args.repeat):
        for spp in args.spp:
            for choice in args.outputs:
                runs.setdefault((spp, choice), []).append(
                    run_config(tmp, spp, choice, args.frames, args.processes, cache)
                )
    rows = []
    for group in runs.values():  # per configuration: the median of each figure over the repeats
        row = dict(group[0])
        for key, value in group[0].items():
            if isinstance(value, float):
                row[key] = statistics.median(g[key] for g in group)
        for ratio, (num, den) in {
            "r_batch": ("batch_wall", "bare"),
            "r_steady": ("steady", "bare"),
            "r_sep": ("process", "batch_wall"),
            "r_cpu": ("cpu_batch", "cpu_bare"),
        }.items():
            vals = sorted(g[num] / g[den] for g in group)
            row[ratio] = statistics.median(vals)
            row[ratio + "_range"] = (vals[0], vals[-1])
        row["bit_identical"] = all(g["bit_identical"] for g in group)
        rows.append(row)
    n = args.frames
    print(
        f"{n} frames, 640×480, checkerboard scene, {os.environ.get('DRJIT_NUM_THREADS')} Dr.Jit threads, "
        f"variant {mi.variant()}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print(
        f"per frame, seconds; × = ratio to the bare mi.render of the same frames (mean of before and after); "
        f"medians of {args.repeat} interleaved run(s)"
    )
    head = (
        f"{'spp':>4} {'outputs':<14}{'bare':>7}{'batch':>7}{'×':>6}{'steady':>8}{'×':>6}"
        f"{'separate':>9}{'sep/batch':>10}{'CPU ×':>7}  files"
    )
    print(head)
    for r in rows:
        print(
            f"{r['spp']:>4} {r['outputs']:<14}{r['bare']:>7.3f}{r['batch_wall']:>7.3f}"
            f"{r['r_batch']:>6.2f}{r['steady']:>8.3f}{r['r_steady']:>6.2f}"
            f"{r['process']:>9.3f}{r['r_sep']:>10.1f}{r['r_cpu']:>7.2f}  {r['files']}"
        )
    print(
        "batch = whole batch wall / frames (plan, load, first compile, writing, hashing included); "
        "steady = first to last manifest line / (frames - 1); separate = one `lenssim render` process "
        "(extrapolated from --processes runs); CPU × = batch CPU / bare CPU (all threads)"
    )
    print("issue 5 asks: batch ≤ 1.2× bare, separate ≥ 3× batch")
    for r in rows:
        lo, hi = r["r_batch_range"]
        print(
            f"spp {r['spp']} {r['outputs']}: batch × over the runs {lo:.2f}–{hi:.2f}; bare before/after "
            f"{r['bare_before']:.3f}/{r['bare_after']:.3f} s; first manifest line after {r['first_line_s']:.2f} s; "
            f"batch frame 0 == bare frame 0 bit for bit: {r['bit_identical']}"
        )
    print(f"outputs in {tmp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
