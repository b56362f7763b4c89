"""Time to accuracy of calibration views: corner error per second of rendering, per sampler.

For each Mitsuba sampler × spp × lens path (the 2× supersampled warp, the warp at 1×, the
ray-space lens mode with no resampling) it renders the same few views of
scenes/calib_checkerboard.toml (1280×960, 9×6 checkerboard, barrel distortion) through
``lenssim calib make``'s own code (:func:`lenssim.calib.dataset.build`), then detects the
corners with ``findChessboardCornersSB`` (the detector ``lenssim calib verify`` uses) on

- ``png``: the 8-bit sRGB PNG every dataset has;
- ``exr``: the linear EXR's G channel (the dataset's detector channel) stretched linearly to
  8 bit (its 0.1th percentile → 0, 99.9th → 255), no sRGB curve;
- ``png+saddle`` / ``exr+saddle``: SB's corners refined to the saddle points of the smoothed linear
  image (lenssim.calib.saddle; the PNG decoded from sRGB, the EXR's G plane as rendered): what
  ``lenssim calib verify`` does by default (``--refine saddle``; ``--refine none`` gives the first two);

and prints, per configuration: the samples taken per output pixel, render seconds per view
(the frame's render + lens + sensor laps of ``render.timings_s``: kernel compiles and the scene
load left out; and the per-view wall time with them), and the mean / max corner error (px) and
the corners found, for each detection. The configurations run in a seeded shuffled order, so
machine load spreads over them. Finally, per detection, the fastest configuration whose mean
error meets --goal-px within --goal-s per view is named (or the most accurate one).

    .venv/bin/python benchmarks/bench_calib_samplers.py [--views 3] [--spp 16,64,256]
        [--samplers independent,stratified,multijitter,orthogonal,ldsampler] [--lens warp2,warp1,rays]
    .venv/bin/python benchmarks/bench_calib_samplers.py --quick     # 2 views, 2 samplers, 16 spp, warp2

Measured (2 cores shared with other jobs, load 2–6: render seconds ±50 %; --spp 4,16,64,256, four
samplers, warp2 and rays, 3 views): SB alone never met 0.02 px (PNG 0.030 px at best, EXR 0.0225 px);
saddle-refined, ldsampler at 64 spp gave 0.0068 px (PNG) / 0.0065 px (EXR) through rays and 0.0074 /
0.0073 px through the 2× warp at 2–5 s per view, 16 spp 0.016 px (rays) / 0.025 px (warp2) at ~1 s.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import time
from pathlib import Path

import numpy as np

from lenssim.rendering import engine

engine.configure_llvm()

ROOT = Path(__file__).resolve().parents[1]
SAMPLERS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
#: detections: label → (the image SB reads, the refinement): SB on the PNG, SB on the linear EXR
#: (8 bit, lenssim.calib.verify.load_linear_gray), each with and without the saddle refinement
DETECTIONS = {
    "png": ("png", "none"),
    "exr": ("exr", "none"),
    "png+saddle": ("png", "saddle"),
    "exr+saddle": ("exr", "saddle"),
}
SOURCES = tuple(DETECTIONS)
#: lens path → scene overrides
LENS_PATHS = {
    "warp2": ["lens.mode=warp", "lens.supersample=2"],
    "warp1": ["lens.mode=warp", "lens.supersample=1"],
    "rays": ["lens.mode=rays"],
}


def corner_errors(folder: Path, data: dict, detection: str) -> tuple[np.ndarray, int]:
    """Every detected corner's distance to its true position (px), and the views detected."""
    from lenssim.calib import verify

    source, refine = DETECTIONS[detection]
    errs, found = [], 0
    for v in data["views"]:
        # lenssim calib verify --detect-on png | exr --refine saddle | none
        gray, linear = verify.view_images(folder, v, source, linear=refine == "saddle")
        pts, ids = verify.detect(gray, data["target"], linear)
        if pts is None:
            continue
        truth = np.asarray(v["image_points"], np.float64)
        idx = verify.match(pts, ids, truth, np.asarray(v["visible"], bool))
        errs.append(np.linalg.norm(pts - truth[idx], axis=1))
        found += 1
    return (np.concatenate(errs) if errs else np.array([])), found


def run_config(scene: Path, out: Path, views: int, sampler: str, spp: int, lens: str) -> dict:
    from lenssim.calib import dataset, verify

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    dataset.build(
        scene,
        out,
        views=views,
        spp=spp,
        exr=True,
        stream=open(os.devnull, "w"),
        scene_overrides=[f"render.sampler={sampler}", *LENS_PATHS[lens]],
    )
    wall = time.perf_counter() - t0
    data = verify.read_dataset(out / "dataset.json")
    row = {"sampler": sampler, "spp": spp, "lens": lens, "views": views, "wall_s": wall}
    row["render_s"] = _render_seconds(out, data)
    row["view_wall_s"] = data["timing"]["per_view_s"]
    row["spp_taken"] = spp_taken(sampler, spp, lens)
    for source in SOURCES:
        e, found = corner_errors(out, data, source)
        row[source] = {
            "mean": float(e.mean()) if e.size else float("nan"),
            "max": float(e.max()) if e.size else float("nan"),
            "points": int(e.size),
            "views": found,
        }
    return row


def _render_seconds(out: Path, data: dict) -> float:
    """Mean over the views of render + lens + sensor (compiles and loads left out), from each
    view's ``timings_s`` in dataset.json."""
    secs = [
        sum(s for k, s in v["timings_s"].items() if k not in ("load", "compile", "write"))
        for v in data["views"]
        if v.get("timings_s")
    ]
    return float(np.mean(secs)) if secs else float("nan")


def spp_taken(sampler: str, spp: int, lens: str) -> int:
    """Samples taken per output pixel: Mitsuba's sampler rounds its count (stratified, ldsampler:
    a square power of two; orthogonal: a prime's square); the warp renders spp / ss² per ideal
    pixel on ss² ideal pixels per output pixel."""
    import mitsuba as mi

    from lenssim.rendering.renderer import sampler_dict

    ss = 1 if lens == "rays" else int(LENS_PATHS[lens][1].split("=")[1])
    ideal = max(1, int(round(spp / (ss * ss))))
    mi.set_log_level(mi.LogLevel.Error)
    count = mi.load_dict(sampler_dict(sampler, ideal)).sample_count()
    mi.set_log_level(mi.LogLevel.Warn)
    return int(count) * ss * ss


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--spp", default="16,64,256", help="comma-separated spp values (render.spp, per output pixel)")
    ap.add_argument("--samplers", default=",".join(SAMPLERS))
    ap.add_argument("--lens", default="warp2,rays", help=f"lens paths: {', '.join(LENS_PATHS)}")
    ap.add_argument("--quick", action="store_true", help="2 views, stratified + independent, 16 spp, warp2")
    ap.add_argument("--goal-px", type=float, default=0.02)
    ap.add_argument("--goal-s", type=float, default=30.0)
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "calib_checkerboard.toml"))
    ap.add_argument("-o", "--output", default="/tmp/lenssim_bench_calib_samplers")
    ap.add_argument("--keep", action="store_true", help="keep the rendered datasets")
    args = ap.parse_args()
    if args.quick:
        args.views, args.spp, args.samplers, args.lens = 2, "16", "stratified,independent", "warp2"
    spps = [int(s) for s in args.spp.split(",")]
    samplers = args.samplers.split(",")
    lenses = args.lens.split(",")
    for s in samplers:
        if s not in SAMPLERS:
            ap.error(f"--samplers: {s!r} is not one of {', '.join(SAMPLERS)}")
    for s in lenses:
        if s not in LENS_PATHS:
            ap.error(f"--lens: {s!r} is not one of {', '.join(LENS_PATHS)}")
    configs = [(s, n, lp) for n in spps for s in samplers for lp in lenses]
    random.Random(15).shuffle(configs)
    out = Path(args.output)
    rows = []
    print(
        f"{len(configs)} configurations × {args.views} views of {Path(args.scene).name}, cores: {os.cpu_count()}",
        flush=True,
    )
    for k, (s, n, lp) in enumerate(configs):
        row = run_config(Path(args.scene), out / f"{s}_{n}_{lp}", args.views, s, n, lp)
        rows.append(row)
        print(f"[{k + 1}/{len(configs)}] {_line(row)}", flush=True)
        if not args.keep:
            shutil.rmtree(out / f"{s}_{n}_{lp}", ignore_errors=True)
    rows.sort(key=lambda r: (r["lens"], r["spp"], r["sampler"]))
    print()
    print(
        "| sampler | spp (taken) | lens | render s/view | wall s/view | "
        + " | ".join(f"{d} mean / max px" for d in SOURCES)
        + " |"
    )
    print("|---|---|---|---|---|" + "---|" * len(SOURCES))
    for r in rows:
        print(
            f"| {r['sampler']} | {r['spp']} ({r['spp_taken']}) | {r['lens']} | {r['render_s']:.2f} | "
            f"{r['view_wall_s']:.2f} | " + " | ".join(_err(r[s]) for s in SOURCES) + " |"
        )
    for source in SOURCES:
        ok = [
            r
            for r in rows
            if r[source]["mean"] <= args.goal_px and r["render_s"] <= args.goal_s and r[source]["views"] == r["views"]
        ]
        best = min(ok, key=lambda r: r["render_s"]) if ok else min(rows, key=lambda r: r[source]["mean"])
        what = "fastest meeting the goal" if ok else "goal not met; the most accurate"
        print(
            f"{source}: {what}: {best['sampler']} {best['spp']} spp {best['lens']}: "
            f"{best[source]['mean']:.4f} px mean at {best['render_s']:.2f} s/view"
        )


def _err(e: dict) -> str:
    return f"{e['mean']:.4f} / {e['max']:.3f} ({e['views']} views)"


def _line(r: dict) -> str:
    return (
        f"{r['sampler']:<12} spp {r['spp']:>4} ({r['spp_taken']:>4}) {r['lens']:<6} "
        f"render {r['render_s']:6.2f} s/view "
        f"(wall {r['view_wall_s']:6.2f}) " + "  ".join(f"{s} {_err(r[s])}" for s in SOURCES)
    )


if __name__ == "__main__":
    main()
