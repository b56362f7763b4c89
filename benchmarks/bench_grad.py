"""What a gradient costs against the forward frame it differentiates (issue 27: at most 3×, at the
same spp, memory bounded by the frame).

One scene (default ``scenes/checkerboard.toml`` at 1280×960, 64 spp, an OpenCV k1 = −0.12 warp),
one loaded Renderer, in interleaved rounds after one warm-up of each (kernels compiled):

- **forward**: ``lenssim.render(scene, stages=["lens_warp"])``, the frame ``lenssim.grad``
  differentiates (the ideal render, then the warp);
- **gradient**: ``lenssim.grad`` of the L2 loss against a target with respect to ``--params``
  (default fx, fy, c, k1..k3, p1, p2: 9 parameters): the same ideal render, the warp on Dr.Jit's AD
  arrays and its backward pass; ``--pose`` adds the pose (a chief-ray pass for the surface each
  pixel follows), ``--focus`` makes the camera a thin lens and differentiates its focus distance
  and f-number (the pinhole render averaged over 128 aperture points).

The ratio gradient / forward per round, median and range. The AD part works on the frame's
pixels (the held render is an image of the ideal camera whatever the spp), so its memory is the
frame's, not the spp's: the ratio falls as the spp grows (``--spp``).

    .venv/bin/python benchmarks/bench_grad.py [--width 1280 --height 960 --spp 64 --repeat 5] [--pose] [--focus]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "checkerboard.toml"))
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=960)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--pose", action="store_true", help="differentiate the pose too")
    ap.add_argument("--focus", action="store_true", help="a thin lens: differentiate its focus distance and f-number")
    ap.add_argument(
        "--params",
        default="camera.fx_px,camera.fy_px,camera.principal_point_px,lens.distortion.k1,lens.distortion.k2,"
        "lens.distortion.k3,lens.distortion.p1,lens.distortion.p2",
    )
    args = ap.parse_args()

    import numpy as np

    import lenssim
    from lenssim.rendering.renderer import Renderer

    scale = args.width / 640.0
    overrides = [
        f"camera.resolution=[{args.width},{args.height}]",
        f"camera.fx_px={820.0 * scale}",
        f"camera.fy_px={812.5 * scale}",
        f"camera.principal_point_px=[{322.3 * scale},{236.8 * scale}]",
        f"render.spp={args.spp}",
        'lens.distortion.model="opencv"',
        "lens.distortion.k1=-0.12",
    ]
    params = args.params.split(",")
    if args.focus:
        overrides += [
            'camera.model="thinlens"',
            "camera.focal_length_mm=8.0",
            "camera.f_number=2.8",
            "camera.focus_distance_m=0.6",
        ]
        params += ["camera.focus_distance_m", "camera.f_number"]
    if args.pose:
        params.append("camera.pose")
    scene = lenssim.load(args.scene, overrides)
    renderer = Renderer(scene)
    target = np.full((args.height, args.width, 3), 0.5)

    def forward() -> float:
        t0 = time.perf_counter()
        lenssim.render(scene, stages=["lens_warp"], renderer=renderer)
        return time.perf_counter() - t0

    def gradient() -> float:
        from lenssim.frame.grad import grad

        t0 = time.perf_counter()
        grad(scene, params, target, renderer=renderer)
        return time.perf_counter() - t0

    forward(), gradient()  # warm-up: kernels compiled, maps cached
    rows = []
    for i in range(args.repeat):
        t_f, t_g = forward(), gradient()
        rows.append((t_f, t_g))
        print(f"round {i + 1}: forward {t_f:.3f} s, gradient {t_g:.3f} s, ratio {t_g / t_f:.2f}", flush=True)
    ratios = [g / f for f, g in rows]
    print(
        f"\n{args.width}x{args.height}, {args.spp} spp, {os.cpu_count()} CPUs, {len(params)} keys "
        f"({', '.join(params)}):\n  gradient / forward: median {statistics.median(ratios):.2f} "
        f"(range {min(ratios):.2f}-{max(ratios):.2f}, {len(ratios)} rounds); asked <= 3"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
