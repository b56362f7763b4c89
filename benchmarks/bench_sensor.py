"""Benchmark: the whole sensor stage on a 4096×3072 frame vs a 64-spp render of the same frame.

    .venv/bin/python benchmarks/bench_sensor.py [--render-spp 4] [--repeat 3] [--no-render]

Prints ms per frame for each example sensor (radiance → raw DN + electrons + preview), and the time of
an ``llvm_ad_rgb`` render of a small scene at the same resolution. To keep the benchmark short the
render runs at ``--render-spp`` samples per pixel and is scaled to 64 spp (Mitsuba's cost is linear in
spp: one kernel, samples in a loop; DESIGN.md). The ratio sensor / render(64 spp) must be < 2 %.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

W, H = 4096, 3072


def bench_sensor(repeat: int) -> dict[str, float]:
    from lenssim.sensor.config import sensor_from_file
    from lenssim.sensor.pipeline import Optics, simulate

    rng = np.random.default_rng(0)
    # a radiance image with structure (not a constant), ~30 % of saturation on average
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    base = (0.5 + 0.4 * np.sin(xx / 37.0) * np.cos(yy / 53.0)).astype(np.float32)
    out = {}
    for name, level in (("sony_icx285al", 0.012), ("nikon_d5100_cmos", 0.5)):
        cfg = sensor_from_file(name)
        rad = np.empty((H, W, 3), np.float32)
        for c, g in enumerate((0.9, 1.0, 0.7)):
            rad[..., c] = base * (level * g)
        rad += rng.random((H, W, 3), dtype=np.float32) * np.float32(0.01 * level)
        simulate(rad[:64, :64], cfg, Optics(4.0), None, seed=0)  # warm caches of the response
        times = []
        for i in range(repeat):
            t = time.perf_counter()
            fr = simulate(rad, cfg, Optics(4.0), None, seed=0, frame_index=i)
            times.append(time.perf_counter() - t)
        out[name] = min(times) * 1e3
        st = fr.stats
        print(f"sensor {name:18s} {W}x{H}: {min(times) * 1e3:7.0f} ms/frame (best of {repeat}; "
              f"median {np.median(times) * 1e3:.0f} ms)  mean {st['mean_electrons_e']:.0f} e-, "
              f"clipped {st['clipped_adc_high_px']} px")
    return out


def bench_render(spp: int) -> float:
    from lenssim import engine

    engine.configure_llvm()
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "path", "max_depth": 4},
        "sensor": {"type": "perspective", "fov": 40, "to_world": mi.ScalarTransform4f().look_at(
            origin=[0, 1, 4], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"}},
            "sampler": {"type": "stratified", "sample_count": spp}},
        "light": {"type": "constant", "radiance": 1.0},
        "sphere": {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5,
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.8, 0.3, 0.2]}}},
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(5),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "checkerboard"}}},
    })
    img = mi.render(scene, spp=1)  # compile
    t = time.perf_counter()
    img = mi.render(scene, spp=spp)
    np.asarray(img)
    dt = time.perf_counter() - t
    print(f"render llvm_ad_rgb {W}x{H} at {spp} spp: {dt:.1f} s  → 64 spp ≈ {dt * 64 / spp:.0f} s "
          f"(threads: {os.environ.get('DRJIT_NUM_THREADS', 'all')})")
    return dt * 64 / spp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--render-spp", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-render", action="store_true")
    a = ap.parse_args()
    sens = bench_sensor(a.repeat)
    if not a.no_render:
        r64 = bench_render(a.render_spp)
        for name, ms in sens.items():
            print(f"{name}: sensor / render(64 spp) = {ms / 1e3 / r64 * 100:.2f} %  (limit 2 %)")


if __name__ == "__main__":
    main()
