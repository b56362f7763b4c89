"""Peak memory of ``lenssim render`` vs a bare Mitsuba render with an EXR write, one process per case.

    .venv/bin/python benchmarks/bench_memory.py [--width 4096 --height 3072 --spp 1 --repeat 2]

The same scene for both (scenes/checkerboard.toml at the given resolution, K scaled with it):

  * bare:    ``mi.load_dict`` of the Mitsuba scene dict lenssim builds (its shapes, lights and
             integrator) with Mitsuba's own ``perspective`` sensor, the same film (float32 RGB, box
             filter) and sampler, ``mi.render``, then ``mi.Bitmap(image).write("bare.exr")``;
  * lenssim: ``lenssim.cli.main(["render", ...])`` as a user runs it, with the default files
             (EXR + PNG + JSON), with ``render.outputs = ["exr"]``, and (case ``lenssim-depth``,
             not in the default cases: the bare render has no depth map) with ``--depth``.

Each case runs in a fresh Python process (imports included on both sides); its peak resident
set size is the child's ``ru_maxrss`` (``os.wait4``). Cases are interleaved over ``--repeat``
rounds; the script prints each peak and the ratio to the bare render of the same round, with its
range over the rounds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SCENE = os.path.join(ROOT, "scenes", "checkerboard.toml")

CHILD = r"""
import sys, os
sys.path.insert(0, {root!r})
from lenssim.rendering import engine
engine.configure_llvm()
case, out, W, H, spp = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
s = W / 640.0
overrides = [f"camera.resolution=[{{W}}, {{H}}]", f"camera.fx_px={{820.0 * s}}", f"camera.fy_px={{812.5 * s}}",
             f"camera.principal_point_px=[{{322.3 * s}}, {{236.8 * s}}]", f"render.spp={{spp}}"]
if case == "bare":
    import math
    import mitsuba as mi
    import lenssim
    from lenssim.rendering import mitsuba_scene
    from lenssim.rendering import renderer as rmod
    scene = lenssim.load({scene!r}, overrides=overrides)
    engine.set_variant(scene.render.variant, spectral=scene.render.spectral)
    cam = scene.camera
    d = mitsuba_scene.scene_dict(scene)
    c, r = cam.centre, cam.rotation
    d["sensor"] = {{"type": "perspective", "fov": math.degrees(2 * math.atan(cam.width / (2 * cam.fx))),
                   "fov_axis": "x",
                   "to_world": mi.ScalarTransform4f().look_at(origin=c.tolist(), target=(c + r[2]).tolist(),
                                                              up=(-r[1]).tolist()),
                   "film": rmod.film_dict(cam.width, cam.height),
                   "sampler": rmod.sampler_dict(scene.render.sampler, spp)}}
    d["integrator"] = mitsuba_scene.integrator_dict(scene.render)
    mis = mi.load_dict(d)
    img = mi.render(mis, spp=spp, seed=1)
    mi.Bitmap(img).write(os.path.join(out, "bare.exr"))
else:
    from lenssim.cli import main
    extra = {{"lenssim-exr": ["--set", 'render.outputs=["exr"]'], "lenssim-depth": ["--depth"]}}.get(case, [])
    if os.environ.get("BENCH_MEMORY_OLD_DEPTH"):  # the whole-frame depth map of before (a before/after check)
        import importlib.util
        from lenssim.rendering import renderer
        spec = importlib.util.spec_from_file_location("renderer_old", os.environ["BENCH_MEMORY_OLD_DEPTH"])
        old = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(old)
        renderer.Renderer.depth_map = old.Renderer.depth_map
    argv = ["render", {scene!r}, "-o", out, "--quiet"] + [a for o in overrides for a in ("--set", o)] + extra
    rc = main(argv)
    if rc:
        sys.exit(rc)
"""


def peak_rss_mb(case: str, width: int, height: int, spp: int) -> float:
    """Run one case in a fresh process; its peak RSS in MB (10⁶ bytes)."""
    with tempfile.TemporaryDirectory() as out:
        code = CHILD.format(root=ROOT, scene=SCENE)
        p = subprocess.Popen([sys.executable, "-c", code, case, out, str(width), str(height), str(spp)])
        _, status, usage = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        if p.returncode != 0:
            raise SystemExit(f"case {case!r} failed with exit status {p.returncode}")
        return usage.ru_maxrss * 1024 / 1e6  # ru_maxrss is in KiB on Linux


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=4096)
    ap.add_argument("--height", type=int, default=3072)
    ap.add_argument("--spp", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cases", default="bare,lenssim,lenssim-exr")
    args = ap.parse_args(argv)
    cases = args.cases.split(",")
    if "bare" not in cases:
        cases.insert(0, "bare")
    print(
        f"{args.width}×{args.height}, {args.spp} spp, {SCENE}; {args.repeat} interleaved rounds, "
        "peak RSS per fresh process"
    )
    peaks: dict[str, list[float]] = {c: [] for c in cases}
    for rnd in range(args.repeat):
        for case in cases:
            peaks[case].append(peak_rss_mb(case, args.width, args.height, args.spp))
        print(f"round {rnd + 1}: " + ", ".join(f"{c} {peaks[c][-1]:.0f} MB" for c in cases), flush=True)
    print(f"{'case':<14} {'peak MB (min–max)':>20} {'× bare (min–max over rounds)':>30}")
    for case in cases:
        ratios = [a / b for a, b in zip(peaks[case], peaks["bare"], strict=True)]
        print(f"{case:<14} {min(peaks[case]):>9.0f}–{max(peaks[case]):<9.0f} {min(ratios):>14.3f}–{max(ratios):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
