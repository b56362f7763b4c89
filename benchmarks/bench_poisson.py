"""Benchmark: exact Poisson shot noise, the Dr.Jit kernel vs numpy's Generator.poisson, in ns/sample.

    .venv/bin/python benchmarks/bench_poisson.py [--size 1920x1080] [--repeat 5] [--means 0.1,3,30,1e4,mixed]

For each mean (``mixed``: a 0–2e4 ramp image, both of the kernel's samplers) the contenders run
interleaved in each of ``--repeat`` rounds on the same float32 image of means:

  * ``kernel``: :func:`lenssim.sensor.noise.poisson_counts` on Dr.Jit (LLVM, all of its threads),
    compiled before the first round;
  * ``numpy``: one ``Generator.poisson`` call on the float64 means (one thread);
  * ``blocks``: :func:`lenssim.sensor.noise.poisson_counts_numpy`, lenssim's numpy fallback
    (Generator.poisson per block of 256 rows, on the sensor's thread pool).

Printed: wall ns/sample as the median and [min–max] over the rounds, and the CPU ns/sample of all
threads (median), which shows the work a multi-threaded wall time hides on a loaded machine.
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

from lenssim.sensor import noise, poisson  # noqa: E402


def means_image(spec: str, w: int, h: int) -> np.ndarray:
    """(h, w) float32 means in e⁻: a constant, or (``mixed``) a ramp from 0 to 2e4 along x."""
    if spec == "mixed":
        return np.broadcast_to(np.linspace(0, 2e4, w, dtype=np.float32), (h, w)).copy()
    return np.full((h, w), np.float32(float(spec)))


def contenders(mean: np.ndarray) -> dict:
    """name -> a function drawing one frame of counts of ``mean``."""
    mean64 = mean.astype(np.float64)
    out = np.empty_like(mean)
    gen = np.random.default_rng(1)
    return {
        "kernel": lambda: noise.poisson_counts(mean, 1, 0, out=out),
        "numpy": lambda: gen.poisson(mean64),
        "blocks": lambda: noise.poisson_counts_numpy(mean, 1, 0, out),
    }


def timed(fn) -> tuple[float, float]:
    """(wall s, CPU s of all threads) of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1920x1080", help="WxH of the image of means")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved rounds (>= 3)")
    ap.add_argument("--means", default="0.1,3,30,1e4,mixed", help="comma-separated means (e-) or 'mixed'")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    print(
        f"Dr.Jit backend: {poisson.backend()}; {w}x{h} = {w * h / 1e6:.2f} M samples; {args.repeat} rounds; "
        f"ns/sample, median [min-max] wall, and CPU (all threads)"
    )
    print(f"{'mean':>8} " + " ".join(f"{n:>30}" for n in ("kernel", "numpy Generator.poisson", "numpy blocks")))
    for spec in args.means.split(","):
        fns = contenders(means_image(spec, w, h))
        fns["kernel"]()  # compile (and load the kernel cache) outside the timing
        runs = {n: [] for n in fns}
        for _ in range(max(3, args.repeat)):
            for name, fn in fns.items():
                runs[name].append(timed(fn))
        cells = []
        for name in fns:
            wall = [t[0] * 1e9 / (w * h) for t in runs[name]]
            cpu = statistics.median(t[1] * 1e9 / (w * h) for t in runs[name])
            cells.append(f"{statistics.median(wall):6.1f} [{min(wall):5.1f}-{max(wall):5.1f}] cpu {cpu:5.1f}")
        print(f"{spec:>8} " + " ".join(f"{c:>30}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
