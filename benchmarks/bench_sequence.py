"""A 50-frame ``lenssim sequence`` against the same frames rendered bare, in one run.

(a) ``lenssim sequence scenes/sequence_pan.toml --fps 50 --duration 1`` (the batch engine, the
    default files: EXR, PNG, JSON with the per-line truth) against 50 bare ``mi.render`` calls of
    the same moving frames (each frame's shutter, the same loaded scene, sensor and spp), and
(b) against ``lenssim batch`` of the same 50 frames without the camera motion (a static batch of
    the same scene, files and spp: what issue 5's batches cost),

repeated ``--repeat`` times, interleaved; prints the per-frame ratios. The scene runs at
640×480, 16 spp, with a 20 µs line delay (its own 500 µs would not fit 50 fps).

    .venv/bin/python benchmarks/bench_sequence.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SCENE = REPO / "scenes" / "sequence_pan.toml"
SETTINGS = {"camera.resolution": "[640,480]", "render.spp": "16", "camera.shutter.line_delay_us": "20"}
FPS, FRAMES = 50.0, 50


def bare(scene, opens_ms) -> float:
    import mitsuba as mi

    from lenssim.rendering.renderer import Renderer

    r = Renderer(scene)
    spp = scene.render.spp

    def frame(open_ms):
        shutter = dataclasses.replace(scene.camera.shutter, open_s=open_ms * 1e-3)
        sensor = r._sensor(dataclasses.replace(scene.camera, shutter=shutter), spp, scene)
        return np.array(mi.render(r.mi_scene, sensor=sensor, integrator=r.integrator, spp=spp, seed=0))

    frame(opens_ms[0])  # compile
    t0 = time.perf_counter()
    for o in opens_ms:
        frame(o)
    return time.perf_counter() - t0


def run_cli(argv) -> float:
    from lenssim.cli import main

    t0 = time.perf_counter()
    if main([str(a) for a in argv]) != 0:
        raise SystemExit(f"failed: {argv}")
    return time.perf_counter() - t0


def static_sweep(folder: Path, opens_ms) -> Path:
    text = SCENE.read_text()
    start = text.index("[camera.motion]")
    end = text.index("[camera.shutter]")
    (folder / "static.toml").write_text(text[:start] + text[end:])
    values = ", ".join(repr(o) for o in opens_ms)
    sets = "\n".join(f'"{k}" = {v}' for k, v in SETTINGS.items())
    sweep = folder / "static_sweep.toml"
    sweep.write_text(
        f'scene = "static.toml"\nname = "f_{{index:03d}}"\n[set]\n{sets}\n'
        f'[[axes]]\nkind = "zip"\n[axes.values]\n"camera.shutter.open_ms" = [{values}]\n'
    )
    return sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    import lenssim
    from lenssim.batch import sequence as seq

    scene = lenssim.load(SCENE, overrides=[f"{k}={v}" for k, v in SETTINGS.items()])
    opens = seq.open_times_ms(scene, FPS, FRAMES)
    sets = [a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]
    work = Path(tempfile.mkdtemp())
    sweep = static_sweep(work, opens)
    to_bare, to_batch = [], []
    for i in range(args.repeat):
        t_bare = bare(scene, opens)
        t_seq = run_cli(
            [
                "sequence",
                SCENE,
                "--fps",
                FPS,
                "--duration",
                FRAMES / FPS,
                "--format",
                "none",
                "-o",
                work / f"seq{i}",
                "--progress",
                "none",
                "--quiet",
                *sets,
            ]
        )
        t_batch = run_cli(["batch", sweep, "-o", work / f"batch{i}", "--progress", "none"])
        to_bare.append(t_seq / t_bare)
        to_batch.append(t_seq / t_batch)
        print(f"round {i}: sequence {t_seq:.2f} s, bare {t_bare:.2f} s, static batch {t_batch:.2f} s")
    shutil.rmtree(work, ignore_errors=True)
    print(
        f"sequence / bare mi.render of the same frames: median {statistics.median(to_bare):.2f}× "
        f"(rounds {', '.join(f'{r:.2f}' for r in to_bare)})"
    )
    print(
        f"sequence / static batch of the same frames:   median {statistics.median(to_batch):.2f}× "
        f"(rounds {', '.join(f'{r:.2f}' for r in to_batch)}); issue 5's batches: 1.13–1.21× bare"
    )


if __name__ == "__main__":
    main()
