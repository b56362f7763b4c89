"""The lens warp vs OpenCV on the same work: lenssim.lens.warp.apply_lens against cv2, interleaved.

    .venv/bin/python benchmarks/bench_warp.py [--sizes 1920x1080,4096x3072] [--repeat 5] [--render-spp 0]
                                              [--backend llvm|cuda]

Same footprint, same taps, same output, for a 3-channel float32 image with the OpenCV distortion
(k1, k2, p1, p2, k3), once with Lensfun TCA on red and blue ("3 maps": each channel its own
map) and once without ("1 map": one map for all channels):

  * 1×: the ideal image at the output's resolution, one bilinear sample per output value
    (4 taps). OpenCV: ``cv2.remap`` bilinear with float32 maps of the output pixel centres.
  * 2×: the default quality mode, the 2× overscanned ideal image, the mean of the output
    pixel's 2×2 bilinear sub-samples (16 taps). OpenCV: ``cv2.remap`` bilinear on the 2× grid
    of sub-sample positions (u + (i + ½)/2 − ½), then ``cv2.resize`` with ``INTER_AREA`` to the
    output size (the 2×2 mean).

OpenCV's maps are the exact per-channel maps (lenssim's inverse model, evaluated once, not
timed: the cached-per-camera case); lenssim's are its own per-camera cache (the first call,
which builds them, is printed apart). lenssim is timed from the render's device tensor to the
numpy image (what the pipeline's ``lens_warp`` stage does) and from numpy to numpy (OpenCV's
input and output). The contenders alternate within each of ``--repeat`` rounds; the ratio
``t(OpenCV) / t(lenssim)`` (> 1: lenssim faster) is printed as the median and the range over
the rounds, with the largest difference between the two outputs (OpenCV rounds its bilinear
weights to 1/32 px), and the same ratio of process CPU time (all threads; steadier than wall
time on a machine that other work shares), the first call's time and the map build's alone
(``warp._source_maps``: the float64 lens model evaluated on the device, every output pixel,
rounded to float32 maps; "3 maps" at 4096×3072 is the 12 MP TCA map), and the load average
before and after (a ratio is only worth quoting when both are low). ``--render-spp N`` also
renders scenes/checkerboard.toml at the first size
with N spp and prints the 2× warp's share of a 64-spp render.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

import numpy as np  # noqa: E402

LENSES = {
    "3 maps": {
        "distortion": {"model": "opencv", "k1": -0.18, "k2": 0.04, "p1": 0.0008, "p2": -0.0005, "k3": -0.005},
        "chromatic": {"model": "tca_poly3", "vr": 1.0008, "cr": 0.0002, "vb": 0.9993, "cb": -0.0001},
    },
    "1 map": {"distortion": {"model": "opencv", "k1": -0.18, "k2": 0.04, "p1": 0.0008, "p2": -0.0005, "k3": -0.005}},
}


#: Dr.Jit's backend for lenssim's side: "llvm" (CPU) or "cuda" (--backend)
BACKEND = "llvm"


def _backend():
    import importlib

    return importlib.import_module(f"drjit.{BACKEND}")


def opencv_maps(K, Ki, size, lens, ss, channels):
    """float32 (mx, my) per channel: the ideal-image position of each sub-sample of the
    (ss·W)×(ss·H) grid, through lenssim's inverse lens model (converged, per channel)."""
    import drjit as dr

    from lenssim.lens import warp

    Float, UInt32 = _backend().Float64, _backend().UInt32  # float64 model, float32 maps: as lenssim's
    W, H = size
    xp = warp.dr_math(BACKEND)
    idx = dr.arange(UInt32, ss * W * ss * H)
    u = (Float(idx % (ss * W)) + 0.5) / ss - 0.5
    v = (Float(idx // (ss * W)) + 0.5) / ss - 0.5
    maps = []
    for ch in channels:
        x, y, _ = warp.source_rays_dr(u, v, K, size, lens, ch, xp)
        qx = float(Ki[0, 0]) * x + float(Ki[0, 1]) * y + float(Ki[0, 2])
        qy = float(Ki[1, 1]) * y + float(Ki[1, 2])
        dr.eval(qx, qy)
        maps.append(
            (
                np.asarray(qx, dtype=np.float32).reshape(ss * H, ss * W),
                np.asarray(qy, dtype=np.float32).reshape(ss * H, ss * W),
            )
        )
    return maps


def opencv_warp(ideal, planes, maps, size, ss):
    """The OpenCV side: remap (per channel with 3 maps, all channels at once with 1), then the
    2×2 mean with INTER_AREA when ss = 2."""
    import cv2

    W, H = size

    def one(img, mx, my):
        out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out if ss == 1 else cv2.resize(out, (W, H), interpolation=cv2.INTER_AREA)

    if len(maps) == 1:
        return one(ideal, *maps[0])
    out = np.empty((H, W, len(maps)), np.float32)
    for c, (mx, my) in enumerate(maps):
        out[..., c] = one(planes[c], mx, my)
    return out


def timed(fn):
    """(wall s, CPU s of the whole process: every thread of OpenCV and Dr.Jit) of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def run_case(spec, lens_name, ss, repeat):
    import drjit as dr

    from lenssim.lens import warp
    from lenssim.lens.config import lens_from_dict

    TensorXf = _backend().TensorXf

    W, H = (int(v) for v in spec.lower().split("x"))
    size = (W, H)
    f = 0.9 * W
    K = np.array([[f, 0, (W - 1) / 2 + 0.3], [0, f, (H - 1) / 2 - 0.2], [0, 0, 1.0]])
    lens = lens_from_dict(LENSES[lens_name])
    Ki, (Wi, Hi) = warp.overscan(K, size, lens, supersample=ss)
    ideal_np = np.random.default_rng(0).random((Hi, Wi, 3), dtype=np.float32)
    ideal_dev = TensorXf(ideal_np)
    dr.eval(ideal_dev)
    maps = opencv_maps(K, Ki, size, lens, ss, (0, 1, 2) if lens_name == "3 maps" else (1,))
    planes = [np.ascontiguousarray(ideal_np[..., c]) for c in range(3)] if len(maps) > 1 else None

    def lens_dev():
        return warp.apply_lens(ideal_dev, Ki, K, size, lens)

    def lens_np():
        return warp.apply_lens(ideal_np, Ki, K, size, lens)

    def cv():
        return opencv_warp(ideal_np, planes, maps, size, ss)

    warp.clear_map_cache()
    t_first = timed(lens_dev)[0]
    t_map = map_build_seconds(warp, K, Ki, size, lens, BACKEND)
    ours, ref = lens_np(), cv()
    diff = float(np.abs(ours[4:-4, 4:-4] - ref[4:-4, 4:-4]).max())
    t = {"dev": [], "np": [], "cv": []}
    cpu = {"dev": [], "np": [], "cv": []}
    for _ in range(repeat):
        for name, fn in (("cv", cv), ("dev", lens_dev), ("np", lens_np)):
            wall_s, cpu_s = timed(fn)
            t[name].append(wall_s)
            cpu[name].append(cpu_s)
    ideal_dev = None  # frees the device copy (lens_dev, its only other user, has run)
    warp.clear_map_cache()
    return t, cpu, t_first, diff, t_map


def map_build_seconds(warp, K, Ki, size, lens, backend):
    """Wall seconds of building the per-camera source maps alone (the float64 lens model on the
    device, rounded to float32; kernels already compiled by the first call), synchronised."""
    import drjit as dr

    xp = warp.dr_math(backend)
    dr.sync_thread()
    t0 = time.perf_counter()
    maps = warp._source_maps(K, Ki, size, lens, 3, xp, None, float("inf"))
    dr.sync_thread()
    del maps
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1920x1080,4096x3072")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--lenses", default="3 maps,1 map")
    ap.add_argument(
        "--render-spp",
        type=int,
        default=0,
        help="also time a render of scenes/checkerboard.toml at the first size with this "
        "many spp, scaled to 64 spp, to put the warp's cost in proportion (0: skip)",
    )
    ap.add_argument(
        "--backend",
        choices=("llvm", "cuda"),
        default="llvm",
        help="Dr.Jit backend of lenssim's warp (cuda: on a GPU machine; OpenCV stays on the CPU)",
    )
    args = ap.parse_args(argv)
    global BACKEND
    BACKEND = args.backend

    import cv2
    import drjit as dr

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (quiet: < 0.3 on 2 cores)")
    print(
        f"backend {BACKEND}; threads: Dr.Jit {dr.thread_count()}, OpenCV {cv2.getNumThreads()}; "
        f"cpu count {os.cpu_count()}; "
        f"{args.repeat} interleaved rounds"
    )
    print(
        f"{'size':>9} | {'lens':<6} | {'work':<24} | {'OpenCV ms':>9} | {'lenssim ms dev→np / np':>22} | "
        f"{'OpenCV/lenssim dev→np':>27} | {'np→np':>21} | {'max |Δ|':>7}"
    )
    print("-" * 148)
    post = {}
    for spec in args.sizes.split(","):
        for lens_name in args.lenses.split(","):
            for ss in (1, 2):
                t, cpu, t_first, diff, t_map = run_case(spec, lens_name, ss, args.repeat)
                r_dev = [c / d for c, d in zip(t["cv"], t["dev"], strict=True)]
                r_np = [c / d for c, d in zip(t["cv"], t["np"], strict=True)]
                r_cpu = [c / d for c, d in zip(cpu["cv"], cpu["dev"], strict=True)]
                work = "1× bilinear (4 taps)" if ss == 1 else "2× footprint (16 taps)"
                med = statistics.median
                print(
                    f"{spec:>9} | {lens_name:<6} | {work:<24} | {med(t['cv']) * 1e3:9.1f} | "
                    f"{med(t['dev']) * 1e3:10.1f} / {med(t['np']) * 1e3:9.1f} | "
                    f"{med(r_dev):6.2f}× ({min(r_dev):.2f}–{max(r_dev):.2f}) | "
                    f"{med(r_np):6.2f}× ({min(r_np):.2f}–{max(r_np):.2f}) | {diff:7.1e}",
                    flush=True,
                )
                if ss == 2:
                    post[(spec, lens_name)] = (med(t["dev"]), t_first)
                print(
                    f"{'':>9} | {'':<6} | CPU time OpenCV/lenssim dev→np {med(r_cpu):.2f}× "
                    f"({min(r_cpu):.2f}–{max(r_cpu):.2f}; {med(cpu['cv']) * 1e3:.1f} / "
                    f"{med(cpu['dev']) * 1e3:.1f} ms); first call (builds the maps): {t_first * 1e3:.0f} ms; "
                    f"the {lens_name} build alone: {t_map * 1e3:.0f} ms"
                )
        print("-" * 148)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.render_spp > 0:
        import dataclasses

        import lenssim
        from lenssim.rendering.renderer import Renderer

        spec = args.sizes.split(",")[0]
        W, H = (int(v) for v in spec.lower().split("x"))
        f = 0.9 * W
        K = np.array([[f, 0, (W - 1) / 2 + 0.3], [0, f, (H - 1) / 2 - 0.2], [0, 0, 1.0]])
        scene = lenssim.load(os.path.join(os.path.dirname(__file__), "..", "scenes", "checkerboard.toml"))
        r = Renderer(scene)
        cam = dataclasses.replace(scene.camera, width=W, height=H, K=K)
        r.render_radiance(cam, 1, 0)  # compile
        t0 = time.perf_counter()
        r.render_radiance(cam, args.render_spp, 0)
        t_render = (time.perf_counter() - t0) * 64 / args.render_spp
        t_warp, t_first = post[(spec, args.lenses.split(",")[0])]
        print(
            f"{spec}: 64-spp render (from {args.render_spp} spp): {t_render:.1f} s; the 2× warp "
            f"{100 * t_warp / t_render:.2f} % of it (a camera's first frame, maps included: "
            f"{100 * (t_first + t_warp) / t_render:.2f} %)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
