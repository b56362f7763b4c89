"""Wall time per view of a calibration dataset vs one bare Mitsuba render of such a frame.

Builds the 30-view 1280×960 dataset of scenes/calib_checkerboard.toml at its default spp
(through the batch engine: one loaded scene, moved cameras) and, in the same run, times a bare
``mi.render`` of the same Mitsuba scene with Mitsuba's own perspective sensor at the ideal
(overscanned, 2× supersampled) size and spp the lens pass needs — the rendering work one view
cannot avoid. Prints both and their ratio.

    .venv/bin/python benchmarks/bench_calib.py [--views 30] [-o /tmp/bench_calib]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
from pathlib import Path

from lenssim.rendering import engine

engine.configure_llvm()

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, default=30)
    ap.add_argument("-o", "--output", default="/tmp/lenssim_bench_calib")
    args = ap.parse_args()
    out = Path(args.output)
    shutil.rmtree(out, ignore_errors=True)

    import drjit as dr
    import mitsuba as mi
    import numpy as np

    from lenssim.calib import dataset

    t0 = time.perf_counter()
    data = dataset.build(
        ROOT / "scenes" / "calib_checkerboard.toml", out, views=args.views, stream=open(os.devnull, "w")
    )
    wall = time.perf_counter() - t0
    per_view = wall / args.views

    # the bare reference: the dataset's own scene file (base scene + target), Mitsuba's sensor
    import lenssim
    from lenssim.lens import warp
    from lenssim.rendering import mitsuba_scene
    from lenssim.rendering import renderer as rmod

    scene = lenssim.load(out / "scene.toml")
    cam = scene.camera
    K_ideal, (wi, hi) = warp.overscan(cam.K, (cam.width, cam.height), scene.lens)
    ss = scene.lens.supersample
    spp = max(1, round(scene.render.spp / ss**2))
    mscene = mi.load_dict(mitsuba_scene.scene_dict(scene))
    view = data["views"][0]
    R, t = np.array(view["R"]), np.array(view["t"])
    # camera pose: the target sits at the world origin, so world→camera is the view's R, t
    c = -R.T @ t
    sensor = mi.load_dict(
        {
            "type": "perspective",
            "fov": math.degrees(2 * math.atan(wi / (2 * K_ideal[0, 0]))),
            "fov_axis": "x",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=c.tolist(), target=(c + R[2]).tolist(), up=(-R[1]).tolist()
            ),
            "film": rmod.film_dict(wi, hi),
            "sampler": rmod.sampler_dict("auto", spp),
        }
    )
    integ = mi.load_dict(mitsuba_scene.integrator_dict(scene.render))

    def bare():
        img = mi.render(mscene, sensor=sensor, integrator=integ, spp=spp, seed=0)
        dr.eval(img)
        np.array(img)

    bare()
    best = min(_timed(bare) for _ in range(3))
    print(
        f"dataset: {args.views} views 1280×960, {scene.render.spp} spp (ideal {wi}×{hi} at {spp} spp): "
        f"{wall:.1f} s in all, {per_view:.2f} s per view (incl. poses, warp, EXR+PNG+JSON, dataset files)"
    )
    print(f"bare mi.render of one such frame: {best:.2f} s  →  per-view / bare = {per_view / best:.2f}×")
    timing = json.loads((out / "dataset.json").read_text()).get("timing", {})
    print("dataset.json timing:", {k: round(v, 3) if isinstance(v, float) else v for k, v in timing.items()})


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
