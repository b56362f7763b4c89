"""Where a whole frame's time goes: the share of everything after the render.

Renders one scene (default ``scenes/checkerboard.toml`` at 1920×1080, 64 spp) as ``lenssim
render`` does, in this process, with the post-render steps the issue lists: the lens warp (an
OpenCV k1 distortion, the default 2× supersampled footprint), the sensor (a preset CMOS with its
Bayer preview) and the default files (EXR zip + PNG + JSON). Each round renders the frame once
and writes it, and reads the frame's ``timings_s`` (:mod:`lenssim.base.timings`; ``write`` filled in by
the write). The figure is a share of the same frame (both sides in one measurement), printed per
round, then as the median and range; one warm-up frame first (kernels, maps, patterns cached).

    .venv/bin/python benchmarks/bench_frame.py [--width 1920 --height 1080 --spp 64 --repeat 3]
          [--set lens.distortion.k1=-0.1 ...] [--no-lens] [--no-sensor] [--diffraction]

Prints per round and summarised: render s, lens s, sensor s, write s, and
(lens + sensor + diffraction + write) / (frame + write) — the issue asks ≤ 5 %.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "checkerboard.toml"))
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-lens", action="store_true", help="no [lens] warp")
    ap.add_argument("--no-sensor", action="store_true", help="no [sensor]")
    ap.add_argument("--diffraction", action="store_true", help="add [lens.diffraction] model = airy")
    ap.add_argument("--set", action="append", default=[], help="extra scene overrides")
    args = ap.parse_args()

    import lenssim
    from lenssim.frame.pipeline import render_frame, write_outputs
    from lenssim.rendering.renderer import Renderer

    overrides = [f"camera.resolution=[{args.width},{args.height}]", f"render.spp={args.spp}"]
    if not args.no_lens:
        # the checkerboard's fx = 820 px is kept, so 1080p is a wide view: a mild barrel that does not fold
        overrides.append("lens.distortion.k1=-0.02")
    if not args.no_sensor:
        overrides += ['sensor.preset="nikon_d5100_cmos"', "camera.f_number=8", "sensor.exposure_ms=10"]
    if args.diffraction:
        overrides.append('lens.diffraction.model="airy"')
    overrides += args.set
    scene = lenssim.load(args.scene, overrides=overrides)
    renderer = Renderer(scene)
    render_frame(scene, renderer)  # warm: kernels compiled, maps and patterns cached
    keys = ("render", "lens", "diffraction", "sensor", "write")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            frame = render_frame(scene, renderer)
            write_outputs(frame, Path(tmp), f"frame{i}", scene.render)
            t = dict(frame.timings_s)
            after = sum(t.get(k, 0.0) for k in ("lens", "diffraction", "sensor", "write"))
            total = sum(v for k, v in t.items()) if "write" in t else sum(t.values())
            share = after / total
            rows.append((t, share))
            print(
                f"round {i + 1}: "
                + "  ".join(f"{k} {t.get(k, 0.0):.3f} s" for k in keys)
                + f"  after-render share {100 * share:.2f} %",
                flush=True,
            )
    shares = [s for _, s in rows]
    print(
        f"\n{args.width}x{args.height}, {args.spp} spp, {os.cpu_count()} CPUs: everything after the render "
        f"(lens + diffraction + sensor + write) / frame = median {100 * statistics.median(shares):.2f} % "
        f"(range {100 * min(shares):.2f}-{100 * max(shares):.2f} %, {len(shares)} rounds); asked <= 5 %"
    )
    for k in keys:
        vals = [t.get(k, 0.0) for t, _ in rows]
        print(f"  {k:12s} median {statistics.median(vals):.3f} s (range {min(vals):.3f}-{max(vals):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
