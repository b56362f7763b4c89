"""From a scene to its output files: render → (lens passes) → (sensor) → EXR/PNG/JSON.

Shared by ``lenssim render`` and the tools built on it; one :class:`Renderer` can be
passed in so many frames reuse one loaded scene.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np

from lenssim import io


def exr_attributes(truth: dict) -> dict:
    """Camera matrices (and the truth minus timings) as EXR header attributes.

    ``K`` (m33f), ``R`` (m33f), ``t`` (v3f), ``worldToCamera`` ([[R, t], [0, 1]], m44f,
    OpenCV camera frame), ``P`` and ``lenssim_truth`` as JSON strings. Wall times are left
    out so the same seed gives byte-identical files.
    """
    cam = truth["camera"]
    rt = np.eye(4)
    rt[:3, :3] = cam["R"]
    rt[:3, 3] = cam["t"]
    stable = copy.deepcopy(truth)
    stable.get("render", {}).pop("wall_time_s", None)
    return {
        "K": np.asarray(cam["K"]),
        "R": np.asarray(cam["R"]),
        "t": np.asarray(cam["t"]),
        "worldToCamera": rt,
        "P": json.dumps(cam["P"]),
        "lenssim_camera_model": cam["model"],
        "lenssim_truth": json.dumps(io._jsonable(stable), sort_keys=True),
    }


def render_frame(scene, renderer=None):
    """Render one frame of ``scene`` (through its lens and sensor passes when it has them).

    ``renderer`` (a :class:`lenssim.renderer.Renderer` whose loaded geometry matches, see
    ``Renderer.accepts``) is reused when given, so many frames share one loaded scene.
    """
    from lenssim.renderer import Renderer

    if renderer is None or not renderer.accepts(scene):
        renderer = Renderer(scene)
    return renderer.render_scene(scene)


def write_outputs(result, out_dir: Path, basename: str) -> list[Path]:
    """Write ``<basename>.exr``, ``.png`` and ``.json`` of a result; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    exr_path = out_dir / f"{basename}.exr"
    png_path = out_dir / f"{basename}.png"
    json_path = out_dir / f"{basename}.json"
    channels = {"RGB": result.image} if result.image.shape[2] == 3 else {"Y": result.image[..., 0]}
    if result.depth is not None:
        channels["Z"] = result.depth
    for name, arr in result.extra.get("exr_channels", {}).items():
        channels[name] = arr
    written = []
    io.write_exr(exr_path, channels, exr_attributes(result.truth))
    written.append(exr_path)
    preview = result.extra.get("preview_u8")
    io.write_png(png_path, preview if preview is not None else io.preview_8bit(result.image))
    written.append(png_path)
    for path, writer in result.extra.get("writers", []):
        writer(out_dir / path)
        written.append(out_dir / path)
    truth = dict(result.truth)
    truth["files"] = {p.suffix.lstrip(".") if p.stem == basename else p.name: p.name for p in written}
    io.write_json(json_path, truth)
    written.append(json_path)
    return written


def render_to_files(scene, out_dir: Path, renderer=None, basename: str | None = None) -> dict:
    result = render_frame(scene, renderer=renderer)
    files = write_outputs(result, Path(out_dir), basename or scene.name)
    return {"files": files, "truth": result.truth, "result": result}
