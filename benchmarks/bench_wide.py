"""A wide-angle lens's cost (issue 24): a 1080p frame of scenes/fisheye_200.toml through its 200°
double-sphere lens (mode "rays": each ray from the model's unprojection in the kernel) vs the
same scene and K through a pinhole, at the same spp, interleaved repeats on one loaded scene
each (kernels compiled before timing), and the per-pair time ratios (median and spread). The
issue asks for at most 1.1×. Two framings: "circle", the whole 200° image circle inside the
frame (the pixels outside it trace no ray), and "full frame", a focal length at which the
circle covers the frame (every pixel traces a ray: the cost of the model's rays themselves).

    .venv/bin/python benchmarks/bench_wide.py [--width 1920 --height 1080 --spp 16 --repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

import lenssim  # noqa: E402
from lenssim.rendering.renderer import Renderer  # noqa: E402

SCENE = ROOT / "scenes" / "fisheye_200.toml"


def scenes(width: int, height: int, spp: int, f_px: float):
    """(the double-sphere scene, the same scene through a pinhole) at ``width``×``height``."""
    size = [
        f"camera.resolution=[{width}, {height}]",
        f"camera.fx_px={f_px}",
        f"camera.fy_px={f_px}",
        f"camera.principal_point_px=[{(width - 1) / 2}, {(height - 1) / 2}]",
        f"render.spp={spp}",
    ]
    wide = lenssim.load(SCENE, overrides=size)
    raw = {key: value for key, value in wide.raw.items() if key != "lens"}  # the same scene, no lens
    pinhole = lenssim.scene.from_dict(raw, source=str(SCENE), base_dir=SCENE.parent)
    return wide, pinhole


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"{args.width}×{args.height}, {args.spp} spp, {args.repeat} interleaved pairs (this machine)")
    circle_f = 110.0 * args.height / 480.0  # the scene's framing: the 200° circle inside the frame
    full_f = 1.05 * 0.5 * (args.width**2 + args.height**2) ** 0.5 / 2.0848  # r(100°) = 2.0848 f: past the corners
    for framing, f_px in (("circle", circle_f), ("full frame", full_f)):
        run(framing, *scenes(args.width, args.height, args.spp, f_px), args.repeat)
    return 0


def run(framing: str, wide, pinhole, repeat: int) -> None:
    renderers = {"double_sphere": Renderer(wide), "pinhole": Renderer(pinhole)}
    frames = {"double_sphere": wide, "pinhole": pinhole}
    for name, r in renderers.items():  # compile each kernel once before timing
        lenssim.render(frames[name], renderer=r)
    times: dict[str, list[float]] = {name: [] for name in renderers}
    valid = None
    for _ in range(repeat):
        for name, r in renderers.items():
            t0 = time.perf_counter()
            result = lenssim.render(frames[name], renderer=r)
            times[name].append(time.perf_counter() - t0)
            if name == "double_sphere":
                valid = result.valid
    ratios = [w / p for w, p in zip(times["double_sphere"], times["pinhole"], strict=True)]
    share = 1.0 if valid is None else float(valid.mean())
    print(f"{framing} (fx = {wide.camera.fx:.1f} px; pixels with a ray: {share:.1%}):")
    for name, ts in times.items():
        print(f"  {name:14s} median {statistics.median(ts):.3f} s  (min {min(ts):.3f}, max {max(ts):.3f})")
    print(
        f"  ratio double_sphere / pinhole: median {statistics.median(ratios):.3f}× "
        f"(min {min(ratios):.3f}, max {max(ratios):.3f}); asked ≤ 1.1×"
    )


if __name__ == "__main__":
    raise SystemExit(main())
