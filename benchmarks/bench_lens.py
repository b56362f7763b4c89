"""Real lens systems (camera.model = "lens"): the three performance checks of issue 13 and the
colour noise of issue 22 §6, in one run:

(a) a render through the shipped double Gauss (each ray weighted for all three channels, see (d))
    vs a thin-lens render of the same scene
    (scenes/checkerboard.toml; the thin lens with the double Gauss's EFL, the same f-number,
    focus, pixel pitch, principal point, resolution and spp), interleaved repeats, the per-pair
    time ratios (median and spread); the issue asks for at most 2×;
(b) the fraction of the kernel's own camera rays that pass the lens on the axis: film samples
    drawn uniformly over the axial pupil bin (sensor radius < film radius / pupil.BINS) and
    uniform aperture samples, run through lenssim.lenssystem.kernel.KernelLens.ray (the code the
    Mitsuba sensor traces, here on Dr.Jit's LLVM backend, RGB mode), counted by weight > 0;
    also at 0.5 and 0.9 of the film radius; the issue asks for at least 60 % on the axis;
(c) ``lenssim lens info`` on the shipped lens with the most surfaces, as a user runs it (a new
    Python process; the best and the median of --repeat), and in-process; the issue asks < 1 s;
(d) colour noise (issue 22 §6): the render of (a) with each ray weighted for all three channels
    (the default, lenssim.lenssystem.kernel.KernelLens.ray_all_channels), with one channel per
    ray (weight 3, the former kernel: the sensor's ``lens_all_channels = False``) and the thin
    lens, --colour-seeds renders each at (a)'s spp, interleaved: the per-pixel variance of each
    channel across the seeds and of R − G and B − G (the colour noise; 0 for the thin lens on
    this grey scene), and the time of the first two, per interleaved pair; then the kernel's own
    rays at three field points of (a)'s pixel: each channel's weight variance over the hero
    weight's (what a lens without colour would have, its vignetting included).

    .venv/bin/python benchmarks/bench_lens.py [--width 640 --height 480 --spp 16 --repeat 5]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()

DGAUSS = ROOT / "lenses" / "dgauss50.toml"


def scene_text(
    model: str,
    width: int,
    height: int,
    spp: int,
    pitch_um: float,
    f_number: float,
    focal_length_mm: float | None = None,
) -> str:
    """scenes/checkerboard.toml with its pinhole camera replaced by ``model`` (lens / thinlens)."""
    import tomllib

    from lenssim.base.jsonfile import toml_text

    doc = tomllib.loads((ROOT / "scenes" / "checkerboard.toml").read_text())
    cam = doc["camera"]
    for key in ("fx_px", "fy_px"):
        cam.pop(key, None)
    cam.update(
        model=model, resolution=[width, height], pixel_pitch_um=pitch_um, f_number=f_number, focus_distance_m=0.75
    )
    cam["principal_point_px"] = [
        cam["principal_point_px"][0] * width / 640,
        cam["principal_point_px"][1] * height / 480,
    ]
    if model == "lens":
        cam["lens_file"] = DGAUSS.as_posix()
    else:
        cam["focal_length_mm"] = focal_length_mm
    doc["render"]["spp"] = spp
    return toml_text(doc)


def load_scene(folder: Path, name: str, text: str):
    import lenssim

    path = folder / f"{name}.toml"
    path.write_text(text)
    return lenssim.load(path)


def bench_render(args, folder: Path):
    from lenssim.rendering.renderer import Renderer

    # pitch: the double Gauss's focal length over the checkerboard scene's fx (820 px) at 640 px
    probe = load_scene(folder, "probe", scene_text("lens", 64, 48, 1, 60.0, args.f_number))
    efl = probe.camera.lens_system.efl_mm
    pitch_um = efl * 1e3 / 820.0 * 640.0 / args.width
    lens_scene = load_scene(
        folder, "lens", scene_text("lens", args.width, args.height, args.spp, pitch_um, args.f_number)
    )
    thin_scene = load_scene(
        folder, "thin", scene_text("thinlens", args.width, args.height, args.spp, pitch_um, args.f_number, efl)
    )
    runs = {}
    for name, scene in (("lens", lens_scene), ("thin", thin_scene)):
        r = Renderer(scene)
        cam = scene.camera
        r.render_radiance(cam, args.spp, 0)  # compile
        runs[name] = (r, cam)
    times = {"lens": [], "thin": []}
    for i in range(args.repeat):
        for name in ("lens", "thin") if i % 2 == 0 else ("thin", "lens"):
            r, cam = runs[name]
            t0 = time.perf_counter()
            r.render_radiance(cam, args.spp, i + 1)
            times[name].append(time.perf_counter() - t0)
    ratios = [a / b for a, b in zip(times["lens"], times["thin"], strict=True)]
    samples = args.width * args.height * args.spp
    print(
        f"(a) render {args.width}×{args.height}, {args.spp} spp, f/{args.f_number:g}, focus 0.75 m, "
        f"{args.repeat} interleaved pairs"
    )
    print(
        f"    double Gauss (lenses/dgauss50.toml, {len(lens_scene.camera.lens_system.prescription.surfaces)} "
        f"surfaces): best {min(times['lens']):.3f} s ({samples / min(times['lens']) / 1e6:.2f} Msamples/s)"
    )
    print(
        f"    thin lens (f = {efl:.4g} mm):           best {min(times['thin']):.3f} s "
        f"({samples / min(times['thin']) / 1e6:.2f} Msamples/s)"
    )
    med = statistics.median(ratios)
    print(
        f"    ratio lens/thin: median {med:.2f}× (pairs in order {', '.join(f'{x:.2f}' for x in ratios)}); "
        f"issue: ≤ 2× -> {'ok' if med <= 2.0 else 'NOT MET'}"
    )
    return med, ratios, lens_scene, thin_scene


def bench_colour(args, lens_scene, thin_scene, folder: Path):
    """(d): colour noise and time of the all-channel kernel vs one channel per ray vs the thin lens."""
    import numpy as np

    from lenssim.rendering.renderer import Renderer

    lens_r, thin_r = Renderer(lens_scene), Renderer(thin_scene)
    sensor = lens_r._sensor(lens_scene.camera, args.spp, lens_scene)  # the sensor render_radiance uses

    def render(mode, seed):
        if mode == "thin":
            return thin_r.render_radiance(thin_scene.camera, args.spp, seed)
        sensor.lens_all_channels = mode == "all"
        return lens_r.render_radiance(lens_scene.camera, args.spp, seed)

    modes = ("all", "one", "thin")
    images, times = {m: [] for m in modes}, {m: [] for m in modes}
    for m in modes:
        render(m, 10_000)  # compile
    for i in range(args.colour_seeds):
        for m in modes if i % 2 == 0 else modes[::-1]:
            t0 = time.perf_counter()
            images[m].append(render(m, 100 + i).astype(np.float64))
            times[m].append(time.perf_counter() - t0)
    sensor.lens_all_channels = True
    print(
        f"(d) colour noise, the render of (a) ({args.spp} spp), {args.colour_seeds} seeds each, interleaved; "
        "per-pixel variance across seeds, mean over the frame:"
    )
    channel_var = {}
    for m, label in (
        ("all", "all channels per ray (default)"),
        ("one", "one channel per ray, weight 3"),
        ("thin", "thin lens"),
    ):
        a = np.stack(images[m])
        var = a.var(axis=0, ddof=1).mean(axis=(0, 1))
        chroma = (a[..., 0] - a[..., 1]).var(axis=0, ddof=1).mean() + (a[..., 2] - a[..., 1]).var(axis=0, ddof=1).mean()
        channel_var[m] = var.mean()
        print(f"    {label:<32} R, G, B {', '.join(f'{v:.2e}' for v in var)}; R−G + B−G {chroma:.2e}")
    print(
        f"    per-channel variance, one channel per ray over all channels: "
        f"{channel_var['one'] / channel_var['all']:.2f}×; all channels over the thin lens: "
        f"{channel_var['all'] / channel_var['thin']:.1f}× (the lens's vignetting and pupil sampling, not colour: "
        "see the kernel's figures below)"
    )
    ratios = sorted(a / b for a, b in zip(times["all"], times["one"], strict=True))
    print(
        f"    time, all channels / one channel: median {statistics.median(ratios):.2f}× "
        f"(pairs {', '.join(f'{x:.2f}' for x in ratios)}); issue: ≤ 1.3× -> "
        f"{'ok' if statistics.median(ratios) <= 1.3 else 'NOT MET'}"
    )
    bench_colour_kernel(lens_scene, args.rays, folder)


def colour_variance_ratios(camera, pixel, n: int, rng) -> tuple[float, float]:
    """(all channels, one channel per ray): the channels' mean weight variance over the hero
    weight's (a lens without colour), for ``n`` uniform samples of ``pixel`` through the kernel."""
    import numpy as np
    from drjit.llvm import Float

    from lenssim.lens.xp import dr_math
    from lenssim.lenssystem.kernel import KernelLens

    kernel = KernelLens(
        camera.lens_system, camera.width, camera.height, camera.K, camera.pixel_pitch_m, dr_math("llvm")
    )
    position = (Float((pixel[0] + rng.random(n)) / camera.width), Float((pixel[1] + rng.random(n)) / camera.height))
    aperture = (Float(rng.random(n)), Float(rng.random(n)))
    _, _, hero_weight, hero = kernel.ray(position, aperture, "rgb")
    _, _, weights = kernel.ray_all_channels(position, aperture)
    w, hero = np.array(hero_weight, np.float64), np.array(hero)
    achromatic = w.var()
    one = np.mean([(3.0 * w * (hero == c)).var() for c in range(3)]) / achromatic
    every = np.mean([np.array(x, np.float64).var() for x in weights]) / achromatic
    return every, one


def bench_colour_kernel(lens_scene, n: int, folder: Path, seed: int = 0) -> None:
    """(d), the kernel's rays: per-channel weight variance over the hero weight's at three pixels
    of (a)'s camera, then at the centre of a 24 × 18 mm sensor of other pixel pitches."""
    import numpy as np

    cam = lens_scene.camera
    rng = np.random.default_rng(seed)
    parts = []
    for fraction in (0.0, 0.5, 0.95):
        px = int(cam.K[0, 2] + fraction * (cam.width - 1 - cam.K[0, 2]))
        py = int(cam.K[1, 2] + fraction * (cam.height - 1 - cam.K[1, 2]))
        every, one = colour_variance_ratios(cam, (px, py), n, rng)
        parts.append(f"{fraction:g} of the way to the corner: all channels {every:.2f}×, one channel {one:.2f}×")
    pitch_um = cam.pixel_pitch_m[0] * 1e6
    print(
        f"    kernel rays ({n} per pixel, {pitch_um:.0f} µm pixels), channel weight variance over the hero "
        "weight's: " + "; ".join(parts) + "; issue: within 1.2× of a lens without colour"
    )
    parts = []
    for pitch in (4.0, 10.0, 25.0, 60.0, 120.0, 250.0):
        w, h = int(24000 / pitch), int(18000 / pitch)
        text = scene_text("lens", w, h, 1, pitch, cam.lens_system.f_number)
        camera = load_scene(folder, f"pitch{pitch:g}", text).camera
        every, one = colour_variance_ratios(camera, (int(camera.K[0, 2]), int(camera.K[1, 2])), n, rng)
        parts.append(f"{pitch:g} µm {every:.2f}× ({one:.2f}×)")
    print(
        "    the same at the centre of a 24 × 18 mm sensor, all channels (one channel) by pixel pitch: "
        + ", ".join(parts)
    )


def pass_fraction(lens_scene, radius_fraction: float, n: int, seed: int = 0) -> float:
    """The fraction of KernelLens.ray's rays with weight > 0 for film samples uniform over the
    pupil bin at ``radius_fraction`` of the film radius (bin 0 for 0) and uniform aperture samples."""
    import drjit as dr
    import numpy as np
    from drjit.llvm import Float

    from lenssim.lens.xp import dr_math
    from lenssim.lenssystem import pupil
    from lenssim.lenssystem.kernel import KernelLens

    cam = lens_scene.camera
    ls = cam.lens_system
    kernel = KernelLens(ls, cam.width, cam.height, cam.K, cam.pixel_pitch_m, dr_math("llvm"))
    rng = np.random.default_rng(seed)
    bin_mm = ls.film_radius_mm / pupil.BINS
    index = min(int(radius_fraction * pupil.BINS), pupil.BINS - 1)
    r = np.sqrt(rng.uniform((index * bin_mm) ** 2, ((index + 1) * bin_mm) ** 2, n))
    phi = rng.uniform(0.0, 2.0 * math.pi, n)
    sx, sy = r * np.cos(phi), r * np.sin(phi)  # sensor mm; u − cx = −sx / pitch
    pitch_mm = np.array(cam.pixel_pitch_m) * 1e3
    u = cam.K[0, 2] - sx / pitch_mm[0]
    v = cam.K[1, 2] - sy / pitch_mm[1]
    position = (Float((u + 0.5) / cam.width), Float((v + 0.5) / cam.height))
    aperture = (Float(rng.random(n)), Float(rng.random(n)))
    _, _, weight, _ = kernel.ray(position, aperture, "rgb")
    dr.eval(weight)
    return float(np.mean(np.array(weight) > 0))


def bench_pass_fraction(lens_scene, n: int) -> float:
    ls = lens_scene.camera.lens_system
    print(
        f"(b) camera rays passing the double Gauss at f/{ls.f_number:g} (KernelLens.ray, RGB mode, {n} rays per "
        "bin; the pupil bin at each sensor radius):"
    )
    axial = None
    for frac in (0.0, 0.5, 0.9):
        f = pass_fraction(lens_scene, frac, n)
        axial = f if frac == 0.0 else axial
        where = "on the axis (bin 0)" if frac == 0 else f"at {frac:g} of the film radius"
        print(f"    {where:<28} {100 * f:5.1f} %")
    print(f"    issue: ≥ 60 % on the axis -> {'ok' if axial >= 0.6 else 'NOT MET'}")
    return axial


def largest_shipped_lens() -> tuple[Path, int]:
    from lenssim.lenssystem.readers import load_lens

    best = None
    for path in sorted((ROOT / "lenses").iterdir()):
        if path.suffix.lower() in (".toml", ".dat", ".zmx"):
            try:
                count = len(load_lens(path).surfaces)
            except Exception:  # a file the readers refuse is not a shipped lens to time
                continue
            if best is None or count > best[1]:
                best = (path, count)
    return best


def bench_info(repeat: int) -> float:
    import contextlib
    import io

    from lenssim.cli import main

    path, count = largest_shipped_lens()
    rel = path.relative_to(ROOT)
    argv = ["lens", "info", str(rel)]
    wall = []
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "lenssim", *argv], cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL
        )
        wall.append(time.perf_counter() - t0)
    inproc = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            main(argv)
        inproc.append(time.perf_counter() - t0)
    print(
        f"(c) lenssim lens info {rel} ({count} surfaces): new process best {min(wall):.2f} s, median "
        f"{statistics.median(wall):.2f} s; in-process (imports warm) best {min(inproc):.2f} s, median "
        f"{statistics.median(inproc):.2f} s"
    )
    print(f"    issue: < 1 s -> {'ok' if statistics.median(wall) < 1.0 else 'NOT MET'} (median, new process)")
    return statistics.median(wall)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--f-number", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rays", type=int, default=200000, help="(b): rays per pupil bin; (d): per pixel")
    ap.add_argument("--colour-seeds", type=int, default=6, help="(d): renders per kernel (0: skip (d))")
    args = ap.parse_args(argv)
    import drjit as dr

    print(f"threads: Dr.Jit {dr.thread_count()}; cpu count {os.cpu_count()}")
    with tempfile.TemporaryDirectory() as tmp:
        _, _, lens_scene, thin_scene = bench_render(args, Path(tmp))
        bench_pass_fraction(lens_scene, args.rays)
        if args.colour_seeds > 1:
            bench_colour(args, lens_scene, thin_scene, Path(tmp))
    bench_info(args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
