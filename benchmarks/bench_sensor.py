"""Benchmark: the whole sensor stage vs a 64-spp render of the same size, interleaved.

    .venv/bin/python benchmarks/bench_sensor.py [--sizes 1920x1080,4096x3072] [--repeat 3] [--render-spp 4]
                                                [--no-render] [--scene scenes/dof_row.toml]

For each size and each example sensor (the CCD ``sony_icx285al``, the CMOS ``nikon_d5100_cmos``) it
times :func:`lenssim.sensor.pipeline.simulate` (radiance → raw DN + electrons + sRGB preview) on a
structured radiance image at ~30 % of saturation, twice per round:

  * ``warm``: the sensor's fixed patterns (PRNU, DSNU, row/column) already drawn, as from the second
    frame of a batch on;
  * ``cold``: the patterns drawn in the frame (their cache cleared), as in a one-frame ``lenssim render``.

Each round also renders ``scenes/checkerboard.toml`` (or ``--scene``) at the same size with ``--render-spp`` samples
per pixel (Mitsuba, ``llvm_ad_rgb``), scaled to 64 spp: the render's cost is linear in spp (one
kernel, the samples in a loop; DESIGN.md), so the 64-spp figure is an extrapolation from the render
measured in the same round. The contenders alternate within each of ``--repeat`` rounds, and the
ratio sensor / render(64 spp) is printed as the median and the range over the rounds (the issue's
goal: ≤ 1 %). The CPU time of all threads is printed beside the wall time: on a loaded machine it
shows the work the wall time hides. ``--no-render`` prints the sensor times only.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

import numpy as np  # noqa: E402

SENSORS = (("sony_icx285al", 0.012), ("nikon_d5100_cmos", 0.5))  # radiance level for ~30 % of saturation


def radiance(w: int, h: int, level: float) -> np.ndarray:
    """(H, W, 3) float32 radiance with structure (not a constant) around ``level`` W·m⁻²·sr⁻¹."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = (0.5 + 0.4 * np.sin(xx / 37.0) * np.cos(yy / 53.0)).astype(np.float32)
    rad = np.empty((h, w, 3), np.float32)
    for c, g in enumerate((0.9, 1.0, 0.7)):
        rad[..., c] = base * np.float32(level * g)
    rad += np.random.default_rng(0).random((h, w, 3), dtype=np.float32) * np.float32(0.01 * level)
    return rad


CHECKERBOARD = os.path.join(os.path.dirname(__file__), "..", "scenes", "checkerboard.toml")


def make_renderer(w: int, h: int, scene_file: str | None):
    """A function that renders a scene at w×h with n spp and returns its seconds: ``scene_file``
    as ``lenssim render --set camera.resolution=[w,h]`` would, or (None) the checkerboard with
    fx = fy = 0.9·w."""
    import lenssim
    from lenssim.rendering.renderer import Renderer

    if scene_file is None:
        scene = lenssim.load(CHECKERBOARD)
        f = 0.9 * w
        K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
        cam = dataclasses.replace(scene.camera, width=w, height=h, K=K)
    else:
        scene = lenssim.load(scene_file, overrides=[f"camera.resolution=[{w},{h}]"])
        cam = scene.camera
    r = Renderer(scene)
    r.render_radiance(cam, 1, 0)  # compile

    def render(spp: int) -> float:
        t0 = time.perf_counter()
        np.asarray(r.render_radiance(cam, spp, 0))
        return time.perf_counter() - t0

    return render


def spread(values, scale=1.0, fmt="{:.0f}") -> str:
    v = [x * scale for x in values]
    return f"{fmt.format(statistics.median(v))} ({fmt.format(min(v))}–{fmt.format(max(v))})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1920x1080,4096x3072")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--render-spp", type=int, default=4)
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument(
        "--scene",
        default=None,
        help="the scene whose 64-spp render is the reference, at each size (default: the "
        "checkerboard with fx = 0.9·w; scenes/dof_row.toml is the README's default scene)",
    )
    a = ap.parse_args()
    from lenssim.sensor import blocks
    from lenssim.sensor import stages as stages_mod
    from lenssim.sensor.config import sensor_from_file
    from lenssim.sensor.pipeline import Optics, simulate

    print(
        f"threads: sensor pool {blocks.workers()}, Dr.Jit {os.environ.get('DRJIT_NUM_THREADS', 'all')}; "
        f"load average {os.getloadavg()[0]:.1f}; {a.repeat} interleaved rounds, median (min–max)"
    )
    for spec in a.sizes.split(","):
        w, h = (int(v) for v in spec.lower().split("x"))
        sensors = [(name, sensor_from_file(name), radiance(w, h, level)) for name, level in SENSORS]
        for _, cfg, rad in sensors:
            simulate(rad[:64, :64], cfg, Optics(4.0))  # the response and the sRGB table
        render = None if a.no_render else make_renderer(w, h, a.scene)
        t = {(name, kind): [] for name, _, _ in sensors for kind in ("warm", "cold")}
        cpu = {key: [] for key in t}
        t_render = []
        for i in range(a.repeat):
            if render is not None:
                t_render.append(render(a.render_spp) * 64 / a.render_spp)
            for name, cfg, rad in sensors:
                for kind in ("cold", "warm"):  # cold first: it draws the patterns warm then finds
                    if kind == "cold":
                        stages_mod._pattern.cache_clear()
                    t0, c0 = time.perf_counter(), time.process_time()
                    simulate(rad, cfg, Optics(4.0), None, seed=0, frame_index=i)
                    t[(name, kind)].append(time.perf_counter() - t0)
                    cpu[(name, kind)].append(time.process_time() - c0)
        if t_render:
            print(
                f"{spec}: render 64 spp (from {a.render_spp} spp, {os.path.relpath(a.scene or CHECKERBOARD)}) "
                f"{spread(t_render, 1, '{:.1f}')} s"
            )
        for (name, kind), v in t.items():
            line = (
                f"{spec}: sensor {name:17s} {kind}: {spread(v, 1e3)} ms "
                f"(CPU, all threads: {spread(cpu[(name, kind)], 1e3)} ms)"
            )
            if t_render:
                ratios = [s / r for s, r in zip(v, t_render, strict=True)]
                line += f"  = {spread(ratios, 100, '{:.2f}')} % of the render"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
