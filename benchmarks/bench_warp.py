"""Distortion + lateral-CA warp throughput: lenssim (Dr.Jit) vs cv2.remap, side by side, one run.

    .venv/bin/python benchmarks/bench_warp.py [--sizes 1920x1080,4096x3072] [--repeat 7]

The same work for every contender: a 3-channel float32 image, one resampling per channel with its
own map (OpenCV k1, k2, p1, p2, k3 + Lensfun TCA poly3 on red and blue). cv2.remap gets the three
float32 maps precomputed (building them is not timed: the cached-per-camera case) and remaps the
three channel planes; lenssim computes the inverse model inside its kernel. lenssim is timed
  * "1x bilinear": ideal image at the output's resolution (the work cv2.remap does), and
  * "2x footprint (2×2 bilinear)": the quality mode (2x overscanned ideal, the 2x2 sub-sample average),
  from a device-resident TensorXf to a TensorXf (the post-pass as render.py would chain it), and
  once from/to numpy (transfers included). Figures are megapixels (output pixels, all 3 channels)
per second; the best of --repeat runs (the machine is shared, so the best is the least disturbed).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from lenssim import engine  # noqa: E402

engine.configure_llvm()

import numpy as np  # noqa: E402


def best_time(fn, repeat):
    fn()  # warm-up (kernel compile / cache)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1920x1080,4096x3072")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--render-spp", type=int, default=4,
                    help="also time a render of scenes/checkerboard.toml at the first size with this "
                         "many spp, scaled to 64 spp, to put the post-pass cost in proportion (0: skip)")
    args = ap.parse_args(argv)

    import cv2
    import drjit as dr
    from drjit.llvm import TensorXf

    from lenssim.lens import warp
    from lenssim.lens.config import lens_from_dict

    lens = lens_from_dict({
        "distortion": {"model": "opencv", "k1": -0.18, "k2": 0.04, "p1": 0.0008, "p2": -0.0005, "k3": -0.005},
        "chromatic": {"model": "tca_poly3", "vr": 1.0008, "cr": 0.0002, "vb": 0.9993, "cb": -0.0001},
    })
    print(f"threads: Dr.Jit {dr.thread_count()}, OpenCV {cv2.getNumThreads()}; cpu count {os.cpu_count()}")
    print(f"{'size':>10} | {'contender':<34} | {'ms':>8} | {'MP/s':>7} | {'vs remap bilinear':>17}")
    print("-" * 90)
    for spec in args.sizes.split(","):
        W, H = (int(v) for v in spec.lower().split("x"))
        size = (W, H)
        f = 0.9 * W
        K = np.array([[f, 0, (W - 1) / 2 + 0.3], [0, f, (H - 1) / 2 - 0.2], [0, 0, 1.0]])
        mp = W * H / 1e6
        rows = []
        rng = np.random.default_rng(0)
        for ss in (1, 2):
            Ki, (Wi, Hi) = warp.overscan(K, size, lens, supersample=ss)
            ideal_np = rng.random((Hi, Wi, 3), dtype=np.float32)
            ideal = TensorXf(ideal_np)
            dr.eval(ideal)

            def run_dev(ideal=ideal):  # bound now: the loop frees the tensor (del) before the next size
                out = warp.apply_lens(ideal, Ki, K, size, lens, return_numpy=False)
                dr.eval(out)
                dr.sync_thread()

            def run_np():
                warp.apply_lens(ideal_np, Ki, K, size, lens)

            name = "1x bilinear" if ss == 1 else "2x footprint (2×2 bilinear)"
            warp.clear_map_cache()
            t0 = time.perf_counter()
            run_dev()
            rows.append((f"lenssim {name} first call (maps)", time.perf_counter() - t0))
            rows.append((f"lenssim {name} (device)", best_time(run_dev, args.repeat)))
            rows.append((f"lenssim {name} (numpy in/out)", best_time(run_np, max(2, args.repeat // 2))))
            if ss == 1:
                # cv2.remap on the same 1x ideal, with the exact per-channel float32 maps
                px = np.stack(np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64)), -1).reshape(-1, 2)
                maps = []
                for ch in range(3):
                    xy = warp.source_normalized(px, K, size, lens, ch)
                    mx = (Ki[0, 0] * xy[:, 0] + Ki[0, 1] * xy[:, 1] + Ki[0, 2]).reshape(H, W).astype(np.float32)
                    my = (Ki[1, 1] * xy[:, 1] + Ki[1, 2]).reshape(H, W).astype(np.float32)
                    maps.append((mx, my))
                planes = [np.ascontiguousarray(ideal_np[..., c]) for c in range(3)]
                for interp, label in ((cv2.INTER_LINEAR, "bilinear"), (cv2.INTER_CUBIC, "bicubic")):
                    def run_cv(interp=interp):
                        out = np.empty((H, W, 3), np.float32)
                        for c in range(3):
                            out[..., c] = cv2.remap(planes[c], maps[c][0], maps[c][1], interp,
                                                    borderMode=cv2.BORDER_REPLICATE)
                    rows.append((f"cv2.remap {label} (3 maps)", best_time(run_cv, args.repeat)))
                # accuracy cross-check: lenssim 1x vs cv2 bilinear on the same data
                ours = warp.apply_lens(ideal_np, Ki, K, size, lens)
                ref = np.stack([cv2.remap(planes[c], *maps[c], cv2.INTER_LINEAR) for c in range(3)], -1)
                diff = float(np.abs(ours[4:-4, 4:-4] - ref[4:-4, 4:-4]).max())
            del ideal
        ref_t = dict(rows)["cv2.remap bilinear (3 maps)"]
        for name, t in rows:
            print(f"{spec:>10} | {name:<34} | {t * 1e3:8.2f} | {mp / t:7.1f} | {ref_t / t:16.2f}x")
        print(f"{spec:>10} | max |lenssim 1x − cv2 bilinear| on random data: {diff:.2e} "
              "(cv2 quantises bilinear weights to 1/32 px)")
        print("-" * 90)
        if args.render_spp > 0 and spec == args.sizes.split(",")[0]:
            import dataclasses

            import lenssim
            from lenssim.renderer import Renderer

            scene = lenssim.load(os.path.join(os.path.dirname(__file__), "..", "scenes", "checkerboard.toml"))
            r = Renderer(scene)
            cam = dataclasses.replace(scene.camera, width=W, height=H, K=K)
            r.render_radiance(cam, 1, 0)  # compile
            t0 = time.perf_counter()
            r.render_radiance(cam, args.render_spp, 0)
            t_render = (time.perf_counter() - t0) * 64 / args.render_spp
            t_post = dict(rows)["lenssim 2x footprint (2×2 bilinear) (numpy in/out)"]
            t_first = dict(rows)["lenssim 2x footprint (2×2 bilinear) first call (maps)"]
            print(f"{spec:>10} | 64-spp render (from {args.render_spp} spp, x{64 // args.render_spp}): {t_render:.1f} s; "
                  f"2x warp per frame {100 * t_post / t_render:.2f} % of it "
                  f"(first frame of a camera, maps included: {100 * (t_first + t_post) / t_render:.2f} %)")
            print("-" * 90)
    return 0


if __name__ == "__main__":
    sys.exit(main())
