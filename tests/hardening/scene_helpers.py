"""Shared helpers for the scene-file hardening tests (corpus and fuzzing).

:func:`base_scene` is one valid scene that uses every section: a pinhole camera, one object of
each shape type (sphere, cube, rectangle, disk, cylinder, mesh) with textured materials, one
light of each type (constant, point, spot, directional, envmap), a lens with distortion,
lateral CA and vignetting, and a sensor. Tests mutate a copy with :func:`set_key` /
:func:`del_key`, write it with :func:`write_scene` next to the support files of
:func:`write_support_files` (mesh, texture, envmap, QE curve), and run the CLI with
:func:`run_render` (fresh working folder, stderr captured, file tree compared before/after).
"""

from __future__ import annotations

import copy
import os
import shutil
from pathlib import Path

import numpy as np
import tomli_w

from lenssim.cli import main

REPO = Path(__file__).resolve().parents[2]
MESH_SOURCE = REPO / "scenes" / "meshes" / "icosphere.obj"

#: Index of each object type / light type in :func:`base_scene`'s lists.
OBJECT_INDEX = {"sphere": 0, "cube": 1, "rectangle": 2, "disk": 3, "cylinder": 4, "mesh": 5}
LIGHT_INDEX = {"constant": 0, "point": 1, "spot": 2, "directional": 3}
#: An envmap light; a scene takes one environment light, so :func:`base_scene` (``envmap=True``) puts it
#: in place of the constant light (lights[0]).
ENVMAP = {"type": "envmap", "file": "env.png", "scale": 0.5, "rotation_deg": [0.0, 90.0, 0.0]}

_BASE = {
    "name": "base",
    "description": "hardening base scene",
    "render": {"spp": 1, "seed": 0, "max_depth": 2},
    "camera": {
        "model": "pinhole",
        "resolution": [32, 24],
        "focal_length_mm": 35.0,
        "sensor_width_mm": 36.0,
        "f_number": 4.0,
        "position": [0.0, 0.5, -3.0],
        "look_at": [0.0, 0.0, 0.0],
    },
    "objects": [
        {
            "type": "sphere",
            "center": [-0.8, 0.3, 0.0],
            "radius": 0.3,
            "material": {
                "type": "diffuse",
                "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": 0.9, "scale": [4.0, 4.0]},
            },
        },
        {
            "type": "cube",
            "position": [0.0, 0.2, 0.5],
            "scale": 0.2,
            "material": {"type": "roughplastic", "diffuse_reflectance": [0.8, 0.2, 0.1], "alpha": 0.2},
        },
        {
            "type": "rectangle",
            "rotation_deg": [-90.0, 0.0, 0.0],
            "scale": 3.0,
            "material": {"type": "diffuse", "reflectance": {"type": "bitmap", "file": "tex.png"}},
        },
        {
            "type": "disk",
            "position": [0.8, 0.4, 0.5],
            "rotation_deg": [0.0, 180.0, 0.0],
            "scale": 0.2,
            "emitter": {"radiance": 2.0},
        },
        {
            "type": "cylinder",
            "p0": [0.6, 0.0, -0.5],
            "p1": [0.6, 0.5, -0.5],
            "radius": 0.1,
            "material": {"type": "roughconductor", "material": "Au", "alpha": 0.1},
        },
        {
            "type": "mesh",
            "file": "mesh.obj",
            "position": [-0.2, 0.3, -0.6],
            "scale": 0.2,
            "material": {"type": "dielectric", "int_ior": 1.5},
        },
    ],
    "lights": [
        {"type": "constant", "radiance": 0.2},
        {"type": "point", "position": [1.0, 2.0, -1.0], "intensity": 5.0},
        {
            "type": "spot",
            "position": [-1.0, 2.0, -1.0],
            "look_at": [0.0, 0.0, 0.0],
            "intensity": 5.0,
            "cutoff_angle_deg": 30.0,
            "beam_width_deg": 20.0,
        },
        {"type": "directional", "direction": [-0.3, -1.0, 0.5], "irradiance": 1.0},
    ],
    "lens": {
        "mode": "warp",
        "supersample": 1,
        "distortion": {"model": "opencv", "k1": -0.05, "k2": 0.01},
        "chromatic": {"model": "tca_poly3", "vr": 1.0005, "vb": 0.9995},
        "vignetting": {"natural": True, "optical": {"k1": -0.1, "k2": 0.0, "k3": 0.0}},
    },
    "sensor": {
        "name": "test",
        "pixel_pitch_um": 5.0,
        "qe_curve": "qe.csv",
        "full_well_e": 20000.0,
        "gain_dn_per_e": 0.2,
        "read_noise_e": 3.0,
        "bit_depth": 12,
        "exposure_ms": 10.0,
        "cfa": "RGGB",
        "stages": {"prnu": True},
        "ptc": {"levels": 10},
    },
}

#: Extra valid tables: one per camera model, lens distortion / chromatic model.
CAMERAS = {
    "pinhole": _BASE["camera"],
    "thinlens": dict(_BASE["camera"], model="thinlens", focus_distance_m=3.0, aperture_blades=6),
    "orthographic": {
        "model": "orthographic",
        "resolution": [32, 24],
        "view_width_m": 3.0,
        "position": [0.0, 0.5, -3.0],
        "look_at": [0.0, 0.0, 0.0],
    },
    "weak_perspective": dict(_BASE["camera"], model="weak_perspective", reference_depth_m=3.0),
    "equirectangular": {
        "model": "equirectangular",
        "resolution": [32, 16],
        "longitude_range_deg": [-120.0, 120.0],
        "position": [0.0, 0.5, -3.0],
        "look_at": [0.0, 0.0, 0.0],
    },
}
DISTORTIONS = {
    "opencv": {"model": "opencv", "k1": -0.05, "p1": 0.001, "k3": 0.0, "s1": 0.0},
    "fisheye": {"model": "fisheye", "k1": 0.01, "k2": 0.0, "field_deg": 120.0},
    "poly3": {"model": "poly3", "k1": -0.01},
    "ptlens": {"model": "ptlens", "a": 0.0, "b": -0.01, "c": 0.0},
}
CHROMATICS = {
    "tca_poly3": _BASE["lens"]["chromatic"],
    "axial": {
        "model": "axial",
        "n_d": 1.5168,
        "V_d": 64.17,
        "wavelengths_nm": [610.0, 550.0, 465.0],
        "focus_channel": "G",
    },
}


def base_scene(camera: str = "pinhole", lens: bool = True, sensor: bool = True, envmap: bool = False) -> dict:
    """A deep copy of the valid base scene, with the camera of model ``camera``; ``lens`` /
    ``sensor`` False drop those sections (lens effects need a perspective camera; the orthographic
    and equirectangular cameras have no f-number for the sensor); ``envmap`` puts :data:`ENVMAP`
    in lights[0]."""
    doc = copy.deepcopy(_BASE)
    doc["camera"] = copy.deepcopy(CAMERAS[camera])
    if envmap:
        doc["lights"][0] = copy.deepcopy(ENVMAP)
    if not lens or camera in ("orthographic", "weak_perspective", "equirectangular"):
        doc.pop("lens")
    if not sensor or camera in ("orthographic", "equirectangular"):
        doc.pop("sensor")
    return doc


def _parts(path: str) -> list:
    return [int(p) if p.isdigit() else p for p in path.split(".")]


def set_key(doc: dict, path: str, value) -> dict:
    """Set the dotted ``path`` (list indices as numbers: ``objects.2.material.type``) in ``doc``,
    creating missing tables; returns ``doc``."""
    *parents, last = _parts(path)
    node = doc
    for p in parents:
        node = node[p] if isinstance(node, list) else node.setdefault(p, {})
    node[last] = value
    return doc


def del_key(doc: dict, path: str) -> dict:
    """Remove the dotted ``path`` from ``doc``; returns ``doc``."""
    *parents, last = _parts(path)
    node = doc
    for p in parents:
        node = node[p]
    del node[last]
    return doc


def dumps(doc: dict) -> str:
    """TOML text of ``doc`` (tomli_w writes nan and inf as TOML's ``nan`` / ``inf``)."""
    return tomli_w.dumps(doc)


def write_png(path: Path, height: int = 4, width: int = 8) -> None:
    from lenssim.base.png import write_png as _write

    ramp = np.linspace(0, 255, height * width * 3).reshape(height, width, 3).astype(np.uint8)
    _write(path, ramp)


def write_support_files(folder: Path) -> None:
    """The files the base scene refers to: mesh.obj, tex.png, env.png, qe.csv."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(MESH_SOURCE, folder / "mesh.obj")
    write_png(folder / "tex.png")
    write_png(folder / "env.png", 8, 16)
    (folder / "qe.csv").write_text("# wavelength_nm, qe\n350, 0.1\n550, 0.6\n800, 0.3\n1050, 0.05\n")


def write_scene(folder: Path, doc_or_text, name: str = "scene.toml") -> Path:
    """Write a scene (a dict, serialised with tomli_w, or TOML text or bytes as is) into ``folder``."""
    path = folder / name
    if isinstance(doc_or_text, bytes):
        path.write_bytes(doc_or_text)
    else:
        path.write_text(doc_or_text if isinstance(doc_or_text, str) else dumps(doc_or_text), encoding="utf-8")
    return path


def tree(root: Path) -> dict:
    """Every file and folder under ``root``: relative path → (size, mtime_ns) (folders: None)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root) + "/"] = None
        for f in filenames:
            st = os.stat(os.path.join(dirpath, f))
            out[os.path.relpath(os.path.join(dirpath, f), root)] = (st.st_size, st.st_mtime_ns)
    return out


def run_render(tmp_path: Path, capsys, monkeypatch, doc_or_text, args=(), support=True, files=None):
    """Run ``lenssim render scene.toml -o out`` with the working folder a fresh ``tmp_path/work``
    holding the scene, the support files (``support``) and ``files`` (name → str or bytes).

    Returns ``(rc, stderr, scene_path, out_path, before, after)``, where before/after are
    :func:`tree` snapshots of ``tmp_path`` taken around the call.
    """
    work = tmp_path / "work"
    if support:
        write_support_files(work)
    else:
        work.mkdir(parents=True, exist_ok=True)
    for name, content in (files or {}).items():
        (work / name).write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    scene = write_scene(work, doc_or_text)
    out = tmp_path / "out"
    monkeypatch.chdir(work)
    capsys.readouterr()
    before = tree(tmp_path)
    rc = main(["render", str(scene), "-o", str(out), *args])
    after = tree(tmp_path)
    return rc, capsys.readouterr().err, scene, out, before, after


def assert_refused(tmp_path, capsys, monkeypatch, doc_or_text, where: str, args=(), support=True, files=None) -> str:
    """Run the render and check the refusal: exit 2, one stderr line starting with
    ``lenssim: error: <where>`` (``where`` is e.g. ``{scene}: camera.f_number:``; ``{scene}`` is
    replaced by the scene path, ``{work}`` by its folder), no traceback, no file written or
    changed anywhere under ``tmp_path``. Returns the line."""
    rc, err, scene, out, before, after = run_render(tmp_path, capsys, monkeypatch, doc_or_text, args, support, files)
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1, err
    expected = "lenssim: error: " + where.replace("{scene}", str(scene)).replace("{work}", str(scene.parent))
    assert lines[0].startswith(expected), f"expected {expected!r}\n     got {lines[0]!r}"
    assert len(lines[0]) > len(expected) + 3, f"no reason given: {lines[0]!r}"
    assert before == after, f"files changed: {sorted(set(after) ^ set(before))}"
    assert not out.exists() or not any(out.iterdir()), "partial output written"
    return lines[0]
