"""Batch throughput: 50 frames at 640×480 with moved cameras, three ways, side by side.

1. ``lenssim batch`` (this process, inline engine): plan + load once + 50 frames, each written as
   EXR + PNG + JSON, hashed and recorded in the manifest. Whole wall time, load included.
2. Bare ``mi.render`` of each frame on a loaded scene (the same Mitsuba scene dict from
   ``lenssim.mitsuba_scene.scene_dict`` and the same sensor/film/sampler), pixels copied to
   numpy, nothing written. The scene load and one warm-up render are not timed.
3. Separate ``lenssim render`` processes: ``--processes`` of them are timed (default 5) and the
   mean is extrapolated to 50 frames (said so in the output).

Run: ``.venv/bin/python benchmarks/bench_batch.py [--spp 4] [--frames 50] [--processes 5]``.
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
from lenssim import engine  # noqa: E402

engine.configure_llvm()

ROOT = Path(__file__).resolve().parents[1]
SWEEP = """
scene = "{scene}"
name = "bench_{{index:03d}}"
[set]
"render.spp" = {spp}
"camera.resolution" = [640, 480]
[[axes]]
kind = "random"
count = {frames}
seed = 42
[axes.values]
"camera.position" = {{ dist = "uniform", low = [-0.2, -0.15, -0.9], high = [0.2, 0.15, -0.6] }}
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--processes", type=int, default=5)
    args = ap.parse_args(argv)
    scene_path = ROOT / "scenes" / "checkerboard.toml"
    tmp = Path(tempfile.mkdtemp(prefix="lenssim-bench-batch-"))
    sweep_file = tmp / "bench.toml"
    sweep_file.write_text(SWEEP.format(scene=scene_path, spp=args.spp, frames=args.frames))

    from lenssim.batch import engine as batch_engine
    from lenssim.batch import manifest, sweep, worker

    # A. bare mi.render on a loaded scene (timed before and after the batch: the machine is shared)
    import mitsuba as mi
    import numpy as np

    from lenssim import mitsuba_scene
    from lenssim.renderer import film_dict, sampler_dict

    sw = sweep.load(sweep_file)
    plan = batch_engine.plan(sw)
    base = worker.base_scene(str(sw.scene_path), sw.fixed)
    scenes = [worker.frame_scene(base, f.task_frame()) for f in plan.frames]
    engine.set_variant(base.render.variant, spectral=base.render.spectral)
    from lenssim.camera import raygen
    mi_scene = mi.load_dict(mitsuba_scene.scene_dict(base))
    integrator = mi.load_dict(mitsuba_scene.integrator_dict(base.render))
    cam0 = scenes[0].camera
    sensor = raygen.make_sensor(cam0, film_dict(cam0.width, cam0.height),
                                sampler_dict(base.render.sampler, args.spp))
    np.array(mi.render(mi_scene, sensor=sensor, integrator=integrator, spp=args.spp, seed=0))  # warm-up

    first = {}

    cpu = {}

    def bare_pass() -> float:
        total = 0.0
        c0 = time.process_time()
        for s in scenes:
            t = time.perf_counter()
            sensor.set_camera(s.camera)
            img = mi.render(mi_scene, sensor=sensor, integrator=integrator, spp=args.spp, seed=s.render.seed)
            arr = np.array(img)
            total += time.perf_counter() - t
            first.setdefault("image", arr)
        cpu.setdefault("bare", []).append(time.process_time() - c0)
        return total

    bare_before = bare_pass()

    # B. the batch engine (a fresh Renderer: load and first compile are in its wall time)
    t0, c0 = time.perf_counter(), time.process_time()
    worker._RENDERERS.clear()
    res = batch_engine.run_batch(sweep_file, tmp / "batch", progress="none")
    batch_wall = time.perf_counter() - t0
    cpu["batch"] = time.process_time() - c0
    assert res.exit_code == 0, res
    recs = manifest.read(tmp / "batch" / manifest.MANIFEST).values()
    batch_frame_sum = sum(r["wall_time_s"] for r in recs)
    render_sum = sum(r["render_time_s"] for r in recs)

    bare_after = bare_pass()
    bare_total = (bare_before + bare_after) / 2

    # C. separate lenssim render processes
    import resource

    procs = []
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    for s in scenes[: args.processes]:
        pos = ",".join(repr(v) for v in s.raw["camera"]["position"])
        cmd = [sys.executable, "-m", "lenssim", "render", str(scene_path), "-o", str(tmp / "single"),
               "--spp", str(args.spp), "--seed", str(s.render.seed), "--quiet",
               "--set", "camera.resolution=[640,480]", "--set", f"camera.position=[{pos}]"]
        t = time.perf_counter()
        subprocess.run(cmd, check=True)
        procs.append(time.perf_counter() - t)
    proc_mean = sum(procs) / len(procs)
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu["proc"] = (ru1.ru_utime + ru1.ru_stime - ru0.ru_utime - ru0.ru_stime) / len(procs)

    n = args.frames
    print(f"{n} frames, 640×480, {args.spp} spp, checkerboard scene, "
          f"{os.environ.get('DRJIT_NUM_THREADS')} Dr.Jit threads, variant {mi.variant()}, "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'method':<46}{'total s':>9}{'per frame s':>13}{'× bare':>8}")
    rows = [
        ("bare mi.render, before the batch", bare_before, bare_before / n),
        ("bare mi.render, after the batch", bare_after, bare_after / n),
        ("bare mi.render on a loaded scene: mean", bare_total, bare_total / n),
        ("lenssim batch (load+plan+write+hash, wall)", batch_wall, batch_wall / n),
        ("  frame wall, render+write (overlapped)", batch_frame_sum, batch_frame_sum / n),
        ("  of which rendering (manifest render_time)", render_sum, render_sum / n),
        (f"separate lenssim render (×{len(procs)}, extrapolated)", proc_mean * n, proc_mean),
    ]
    for name, tot, per in rows:
        print(f"{name:<46}{tot:>9.2f}{per:>13.3f}{per / (bare_total / n):>8.2f}")
    bare_cpu = sum(cpu["bare"]) / len(cpu["bare"]) / n
    print(f"CPU time per frame (all threads; less sensitive to other load): bare {bare_cpu:.3f} s, "
          f"batch {cpu['batch'] / n:.3f} s ({cpu['batch'] / n / bare_cpu:.2f}×), "
          f"separate process {cpu['proc']:.3f} s ({cpu['proc'] / bare_cpu:.2f}×)")
    print(f"batch per frame / bare per frame:        {batch_wall / bare_total:.2f}  (issue asks <= 1.2)")
    print(f"separate processes / batch:              {proc_mean * n / batch_wall:.1f}×  (issue asks >= 3)")
    from lenssim import io

    same = np.array_equal(io.read_exr(tmp / "batch" / "bench_000.exr")[0]["RGB"], first["image"])
    print(f"batch frame 0 == bare mi.render of frame 0 (bit for bit): {same}")
    print(f"outputs in {tmp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
