"""A moving camera's frame vs a static one (issue 14's performance check), in one run.

scenes/checkerboard.toml at the same resolution and spp, three cameras on one loaded scene
(one :class:`lenssim.rendering.renderer.Renderer`):

- static:  the scene's camera;
- global:  [camera.motion] a pan of 30 °/s with 0.1 m/s sideways, a global shutter open 10 ms;
- rolling: the same motion, a rolling shutter (30 µs per row, 1 ms per row open).

Each is rendered once to compile, then ``--repeat`` rounds, the order rotating each round; each
frame is ``lenssim.render(scene, renderer=r)`` (the radiance and the truth: a rolling shutter's truth holds a pose
and IMU rates per row). Printed: the best time of each and the per-round ratios moving/static
(median and the rounds in order); the issue asks for at most 1.15×.

    .venv/bin/python benchmarks/bench_motion.py [--width 640 --height 480 --spp 16 --repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

SHUTTERS = {
    "static": None,
    "global": {"type": "global", "exposure_ms": 10.0},
    "rolling": {"type": "rolling", "exposure_ms": 1.0, "line_delay_us": 30.0},
}


def scene_text(width: int, height: int, spp: int, shutter: dict | None) -> str:
    """scenes/checkerboard.toml at ``width``×``height`` and ``spp``, moving when ``shutter`` is given."""
    import tomllib

    from lenssim.base.jsonfile import toml_text

    doc = tomllib.loads((ROOT / "scenes" / "checkerboard.toml").read_text())
    cam = doc["camera"]
    for key, scale in (("fx_px", width / 640), ("fy_px", height / 480)):
        cam[key] = cam[key] * scale
    cx, cy = cam["principal_point_px"]
    cam["principal_point_px"] = [cx * width / 640, cy * height / 480]
    cam["resolution"] = [width, height]
    if shutter is not None:
        cam["motion"] = {"angular_velocity_deg_s": [0.0, 30.0, 0.0], "linear_velocity_m_s": [0.1, 0.0, 0.0]}
        cam["shutter"] = dict(shutter)
    doc["render"]["spp"] = spp
    return toml_text(doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    import drjit as dr

    import lenssim
    from lenssim.rendering.renderer import Renderer

    print(f"threads: Dr.Jit {dr.thread_count()}; cpu count {os.cpu_count()}")
    with tempfile.TemporaryDirectory() as tmp:
        scenes = {}
        for name, shutter in SHUTTERS.items():
            path = Path(tmp) / f"{name}.toml"
            path.write_text(scene_text(args.width, args.height, args.spp, shutter))
            scenes[name] = lenssim.load(path)
    renderer = Renderer(scenes["static"])
    names = list(SHUTTERS)
    for name in names:
        assert renderer.accepts(scenes[name])
        lenssim.render(renderer.scene, renderer=renderer, camera=scenes[name].camera, spp=args.spp, seed=0)  # compile
    times = {name: [] for name in names}
    for i in range(args.repeat):
        order = names[i % 3 :] + names[: i % 3]
        for name in order:
            t0 = time.perf_counter()
            lenssim.render(renderer.scene, renderer=renderer, camera=scenes[name].camera, spp=args.spp, seed=i + 1)
            times[name].append(time.perf_counter() - t0)
    samples = args.width * args.height * args.spp
    print(
        f"frame {args.width}×{args.height}, {args.spp} spp, scenes/checkerboard.toml, {args.repeat} rounds "
        f"(order rotating), lenssim.render on one Renderer (radiance + truth), one loaded scene; "
        f"Mitsuba scene loads: "
        f"{renderer.loads}"
    )
    for name in names:
        best = min(times[name])
        print(
            f"    {name:<8} best {best:.3f} s ({samples / best / 1e6:.2f} Msamples/s), median "
            f"{statistics.median(times[name]):.3f} s"
        )
    ok = True
    for name in ("global", "rolling"):
        ratios = [a / b for a, b in zip(times[name], times["static"], strict=True)]
        med = statistics.median(ratios)
        ok = ok and med <= 1.15
        print(
            f"    ratio {name}/static: median {med:.3f}× (rounds in order {', '.join(f'{x:.2f}' for x in ratios)}; "
            f"best/best {min(times[name]) / min(times['static']):.3f}×); issue: ≤ 1.15× -> "
            f"{'ok' if med <= 1.15 else 'NOT MET'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
