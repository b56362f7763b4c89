"""What optical flow (``flow`` in ``render.aovs``) costs, as a share of a sequence frame.

Renders one frame of a sequence (default ``scenes/sequence_pan.toml``, a rolling-shutter pan, at
1920×1080, 64 spp, its line delay scaled so the readout stays 16 ms; the frame set up as
``lenssim sequence --fps 10`` sets it up: ``render.flow_interval_ms = 100`` and both neighbours
there) in this process, on one loaded scene, in interleaved pairs: the frame without AOVs, then
with ``flow``, each written as ``lenssim render`` writes it (EXR zip + PNG + JSON). One warm-up
frame of each kind first (kernels compiled).

Two figures, both in one run:

- **flow share**: the flow's own work timed alone in each round (the chief-ray pass for its
  surface points, ``lenssim.frame.flow.device_points`` for an ideal camera on a JIT variant, else
  ``Renderer.chief_ray_planes(("ray_point",))``, both reprojections with the
  rolling shutter's fixed point and both occlusion traces, ``lenssim.frame.flow.frame_flow``, and
  writing its six EXR channels, measured as the difference of the EXR write with and without
  them) over the frame without flow. This is the figure the issue's "≤ 5 %" asks about.
- **pair ratio**: (frame with flow) / (frame without) − 1 per interleaved pair, median and range:
  the end-to-end check, as noisy as two renders are (±15 % between frames on 2 cores).

    .venv/bin/python benchmarks/bench_flow.py [--width 1920 --height 1080 --spp 64 --repeat 3] [--native]

``--native``: the scene at its own resolution and spp (160×120, 4 spp for sequence_pan);
``--global-shutter``: the same pan with a global shutter (one reprojection per neighbour, no
fixed point).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import frame_pairs  # noqa: E402  (benchmarks/frame_pairs.py, beside this script)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "sequence_pan.toml"))
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--native", action="store_true", help="the scene's own resolution and spp")
    ap.add_argument("--global-shutter", action="store_true", help="a global shutter instead of the scene's rolling one")
    ap.add_argument("--set", action="append", default=[], help="extra scene overrides")
    args = ap.parse_args()

    import drjit as dr

    import lenssim
    from lenssim.frame import aovs as aov_planes
    from lenssim.frame import flow
    from lenssim.rendering.renderer import Renderer

    size = [] if args.native else [f"camera.resolution=[{args.width},{args.height}]", f"render.spp={args.spp}"]
    scene_path = args.scene
    if args.global_shutter:  # the scene's text with its shutter made global (its line delay dropped)
        text = Path(args.scene).read_text().replace('type = "rolling"', 'type = "global"')
        text = "\n".join(line for line in text.splitlines() if not line.startswith("line_delay_us"))
        scene_path = str(Path(tempfile.mkdtemp()) / Path(args.scene).name)
        Path(scene_path).write_text(text + "\n")
    elif not args.native:
        size.append(f"camera.shutter.line_delay_us={16000.0 / max(args.height - 1, 1)}")
    plain = lenssim.load(scene_path, overrides=[*size, "camera.shutter.open_ms=100", *args.set])
    rich = plain.with_overrides(
        ['render.aovs=["flow"]', "render.flow_interval_ms=100", "render.flow_frames_ms=[0, 1000]"]
    )
    renderer = Renderer(plain)
    assert renderer.accepts(rich)
    cam = rich.camera

    rows = []
    for i, folder, t_plain, t_rich, frame in frame_pairs.interleaved(renderer, plain, rich, args.repeat):
        t0 = time.perf_counter()
        if flow.on_device(renderer, cam, None, None):  # as the pipeline makes them
            surface = flow.device_points(renderer, cam)
            dr.sync_thread()  # Dr.Jit's kernels run asynchronously: the pass's own time
        else:
            chief, poses = flow.chief_camera(cam), flow.chief_pixel_poses(cam)
            surface = renderer.chief_ray_planes(chief, None, ("ray_point",), None, poses)["ray_point"]
        t_pass = time.perf_counter() - t0
        t0 = time.perf_counter()
        flow.frame_flow(rich, renderer, cam, frame.truth, surface)
        t_flow = time.perf_counter() - t0
        layers = aov_planes.exr_channels({k: frame.aovs[k] for k in aov_planes.FLOW_PLANES})
        t_layers = frame_pairs.layers_seconds(folder, frame.image, layers)
        share = (t_pass + t_flow + t_layers) / t_plain
        ratio = t_rich / t_plain - 1.0
        steps = frame.truth["aovs"]["flow_forward"].get("rolling", {}).get("steps")
        rows.append((share, ratio))
        print(
            f"round {i + 1}: frame {t_plain:.2f} s, with flow {t_rich:.2f} s ({100 * ratio:+.2f} %); "
            f"chief-ray pass {t_pass:.3f} s + flow {t_flow:.3f} s (rolling fixed point: {steps} steps) "
            f"+ EXR layers {t_layers:.3f} s = {100 * share:.2f} % of the frame",
            flush=True,
        )
    print(
        f"\n{cam.width}x{cam.height}, {plain.render.spp} spp, {os.cpu_count()} CPUs, {cam.shutter.kind} shutter, "
        "flow forward + backward with occlusion:\n"
        + frame_pairs.summary(
            "flow share (pass + reprojections + occlusion rays + EXR layers)",
            [r[0] for r in rows],
            [r[1] for r in rows],
            5,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
