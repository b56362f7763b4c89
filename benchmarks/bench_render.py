"""lenssim's renderer vs. a bare ``mi.render`` of the same Mitsuba scene dict, in one run.

For the pinhole and the thin lens at 1920×1080 and 64 spp (defaults), prints samples/s of
  - bare:    Mitsuba's own ``perspective`` / ``thinlens`` sensor, ``mi.render`` on the same
             scene dict that lenssim builds (same film, box filter, sampler, integrator),
  - lenssim: ``lenssim.render(scene, renderer=r)`` (lenssim's Python sensor traced into the kernel, full K),
and their ratio (lenssim's overhead: the median of interleaved pairs, each pair's order
alternating), the same ratio of the Dr.Jit kernels' own execution time and of the process's
CPU time (steadier on a machine shared with other work), the operation count of each render
kernel (the per-ray work of the two sensors), then the first vs. second render time of lenssim
with a moved camera (the second must not reload or recompile).

    .venv/bin/python benchmarks/bench_render.py [--width 1920 --height 1080 --spp 64 --repeat 2]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from lenssim.rendering import engine

engine.configure_llvm()


def bare_sensor(camera, film, sampler):
    """Mitsuba's own sensor with the same geometry (square pixels, centred K only)."""
    import mitsuba as mi

    c = camera.centre
    r = camera.rotation
    fwd = r[2]
    up = -r[1]
    to_world = mi.ScalarTransform4f().look_at(origin=c.tolist(), target=(c + fwd).tolist(), up=up.tolist())
    fov = math.degrees(2 * math.atan(camera.width / (2 * camera.fx)))
    d = {"type": "perspective", "fov": fov, "fov_axis": "x", "to_world": to_world, "film": film, "sampler": sampler}
    if camera.model == "thinlens":
        d.update(type="thinlens", aperture_radius=camera.lens_radius_m, focus_distance=camera.focus_distance_m)
    return mi.load_dict(d)


def timed_with_kernels(fn):
    """(wall s, s of Dr.Jit kernel execution, CPU s of this process: all its threads) of one call
    of ``fn``. The CPU time is the steadiest of the three on a machine shared with other work: time
    the scheduler gives to other processes is not counted."""
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # clear
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    kernels = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    return wall, sum(k.get("execution_time", 0.0) for k in kernels) * 1e-3, cpu


def kernel_ops(fn) -> int:
    """The operation count of the largest JIT kernel one call of ``fn`` launches (the render's)."""
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    fn()
    ops = max((k.get("operation_count", 0) for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT), default=0)
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    return ops


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scene", default="scenes/dof_row.toml")
    args = ap.parse_args()

    import drjit as dr
    import mitsuba as mi
    import numpy as np

    import lenssim
    from lenssim.rendering import renderer as rmod

    base_overrides = [
        f"camera.resolution=[{args.width}, {args.height}]",
        f"render.spp={args.spp}",
        "camera.aperture_blades=0",
        "camera.sensor_width_mm=36",
    ]
    print(f"{args.width}×{args.height}, {args.spp} spp, scene {args.scene}, {args.repeat} interleaved pairs")
    print(f"{'model':<10} {'bare Msamples/s':>16} {'lenssim Msamples/s':>19} {'overhead':>9} (median of pairs)")
    samples = args.width * args.height * args.spp
    for model in ("pinhole", "thinlens"):
        overrides = list(base_overrides)
        if model == "pinhole":
            overrides += ["camera.model=pinhole"]
        scene = lenssim.load(args.scene, overrides=overrides)
        r = rmod.Renderer(scene)
        cam = scene.camera
        film = rmod.film_dict(cam.width, cam.height)
        sampler = rmod.sampler_dict(scene.render.sampler, args.spp)
        bare = bare_sensor(cam, film, sampler)

        def run_bare(r=r, bare=bare):  # bound: called in this iteration only
            img = mi.render(r.mi_scene, sensor=bare, integrator=r.integrator, spp=args.spp, seed=0)
            dr.eval(img)
            np.array(img)

        def run_lenssim(r=r):
            lenssim.render(r.scene, renderer=r)

        run_bare(), run_lenssim()  # compile both
        # interleave the two so slow drifts of the machine hit both alike, alternating which goes
        # first so that an order effect favours neither; report the median
        t_bare, t_lens, k_bare, k_lens, c_bare, c_lens = [], [], [], [], [], []
        for i in range(args.repeat):
            for name in ("bare", "lenssim") if i % 2 == 0 else ("lenssim", "bare"):
                wall, kernel, cpu = timed_with_kernels(run_bare if name == "bare" else run_lenssim)
                (t_bare if name == "bare" else t_lens).append(wall)
                (k_bare if name == "bare" else k_lens).append(kernel)
                (c_bare if name == "bare" else c_lens).append(cpu)
        ratios = sorted(b / a for a, b in zip(t_bare, t_lens, strict=True))
        kernel_ratios = sorted(b / a for a, b in zip(k_bare, k_lens, strict=True))
        cpu_ratios = sorted(b / a for a, b in zip(c_bare, c_lens, strict=True))
        med = ratios[len(ratios) // 2]
        print(
            f"{model:<10} {samples / min(t_bare) / 1e6:>16.2f} {samples / min(t_lens) / 1e6:>19.2f} "
            f"{(med - 1) * 100:>8.1f}%   (per-pair ratios {', '.join(f'{x:.3f}' for x in ratios)})"
        )
        print(
            f"{'':<10} kernel time only (Dr.Jit's kernel history): median "
            f"{(statistics.median(kernel_ratios) - 1) * 100:+.1f}% "
            f"(pairs {', '.join(f'{x:.3f}' for x in kernel_ratios)}); "
            f"operations in the render kernel: bare {kernel_ops(run_bare)}, lenssim {kernel_ops(run_lenssim)}"
        )
        print(
            f"{'':<10} CPU time of the process (all threads): median "
            f"{(statistics.median(cpu_ratios) - 1) * 100:+.1f}% (pairs {', '.join(f'{x:.3f}' for x in cpu_ratios)})"
        )

    # first vs. second render with a moved camera, in a fresh Renderer
    scene = lenssim.load(args.scene, overrides=base_overrides)
    t0 = time.perf_counter()
    r = rmod.Renderer(scene)
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    lenssim.render(r.scene, renderer=r)
    t_first = time.perf_counter() - t0
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    moved = scene.camera.with_pose(scene.camera.rotation, scene.camera.translation + np.array([0.05, 0.0, 0.0]))
    t0 = time.perf_counter()
    lenssim.render(r.scene, renderer=r, camera=moved)
    t_second = time.perf_counter() - t0
    hist = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    compiled = sum(1 for k in hist if not k.get("cache_hit"))
    print(
        f"thin lens, new Renderer: scene load {t_load * 1e3:.0f} ms, first render {t_first:.2f} s, "
        f"second render (moved camera) {t_second:.2f} s, kernels compiled for the second: {compiled}"
    )


if __name__ == "__main__":
    main()
