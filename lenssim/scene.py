"""Scene files (TOML): validation, path resolution, ``--set`` overrides, units.

This is the boundary where file units (mm, µm, degrees) become SI (metres, radians) and
where every value is checked. Everything downstream receives a validated :class:`Scene`.
The file format is documented in docs/scene-files.md; the keys of the file's own
tables are declared in :mod:`lenssim.scene_keys`, the reference: each
:class:`~lenssim.schema.Field` gives kind, default, unit and range.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import importlib.util
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from lenssim.camera import frames, thinlens
from lenssim.camera.intrinsics import centred_principal_point, intrinsics_matrix
from lenssim.camera.model import Camera
from lenssim.errors import ConfigError, KeyPathError
from lenssim.formats.exr import DEFAULT_ZIP_LEVEL
from lenssim.inputfile import read_toml, resolve_file
from lenssim.motion.config import MOTION_FIELDS, SHUTTER_FIELDS
from lenssim.names import check_file_stem, file_stem_problem
from lenssim.scene_keys import (
    CAMERA_FIELDS,
    EMITTER_FIELDS,
    FOCAL_PX,
    LIGHT_FIELDS,
    MATERIAL_FIELDS,
    MAX_COORD_M,
    MIN_SIZE_M,
    OBJECT_FIELDS,
    RENDER_FIELDS,
    TEXTURE_FIELDS,
    TOP_FIELDS,
    TRUTH_FIELDS,
)
from lenssim.schema import Field, check_table, check_value, parse_override, suggest, unknown_key_error
from lenssim.xml_guard import check_xml

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr", ".hdr", ".pfm", ".bmp", ".tga")


@dataclasses.dataclass
class RenderSettings:
    spp: int
    sub_frames: int
    seed: int
    variant: str
    integrator: str
    max_depth: int
    sampler: str
    depth_map: bool
    spectral: bool
    outputs: tuple
    exr_compression: str
    exr_zip_level: int = DEFAULT_ZIP_LEVEL


@dataclasses.dataclass(frozen=True)
class TruthSettings:
    """``[truth]``: world directions (unit vectors) for vanishing points; the ground normal (unit)."""

    directions: tuple
    ground_normal: tuple


def check_truth(source, table: dict) -> TruthSettings:
    t = check_table(source, "truth.", table, TRUTH_FIELDS)
    dirs = t["directions"]
    if not isinstance(dirs, list):
        raise ConfigError(source, "truth.directions", f"must be a list of [x, y, z] directions, got {dirs!r}")
    if len(dirs) > 1000:
        raise ConfigError(source, "truth.directions", f"at most 1000 directions (got {len(dirs)})")
    keyed = [(f"truth.directions[{i}]", check_value(source, f"truth.directions[{i}]", d, Field("vec3")))
             for i, d in enumerate(dirs)] + [("truth.ground_normal", t["ground_normal"])]
    unit = []
    for key, d in keyed:
        largest = max(abs(x) for x in d)
        if largest == 0.0:
            raise ConfigError(source, key, f"must be a non-zero direction (got {d!r})")
        v = np.asarray(d, np.float64) / largest  # scaled first: the norm of [1e308, ...] would overflow
        unit.append(tuple(float(x) for x in v / np.linalg.norm(v)))
    return TruthSettings(directions=tuple(unit[:-1]), ground_normal=unit[-1])


@dataclasses.dataclass
class Scene:
    """A validated scene: SI units, absolute paths, ready to render."""

    name: str
    source: str
    base_dir: Path
    camera: Camera
    render: RenderSettings
    objects: list[dict]
    lights: list[dict]
    base: Path | None = None
    lens: Any = None
    sensor: Any = None
    diffraction: Any = None  # [lens.diffraction]: lenssim.diffraction.config.DiffractionConfig, or None
    truth: TruthSettings = dataclasses.field(default_factory=lambda: TruthSettings((), (0.0, 1.0, 0.0)))
    raw: dict = dataclasses.field(default_factory=dict, repr=False)

    def with_overrides(self, overrides) -> Scene:
        """A new Scene with ``--set``-style overrides applied to this one's file content."""
        raw = copy.deepcopy(self.raw)
        apply_overrides(raw, overrides, self.source)
        return from_dict(raw, source=self.source, base_dir=self.base_dir, name=self.name)


# -- loading ---------------------------------------------------------------------------------
def load(path: str | os.PathLike, overrides=None, values: dict | None = None) -> Scene:
    """Load and validate a scene file; ``overrides`` are ``"key.path=value"`` strings (``--set``),
    ``values`` typed values by dotted key (:func:`apply_values`), applied after them."""
    path = Path(path)
    raw = read_toml(path)
    apply_overrides(raw, overrides or [], str(path))
    apply_values(raw, values or {})
    return from_dict(raw, source=str(path), base_dir=path.resolve().parent)


def from_dict(raw: dict, source: str = "<dict>", base_dir: str | os.PathLike = ".", name: str | None = None) -> Scene:
    """Validate a scene given as a dict (the parsed TOML)."""
    base_dir = Path(base_dir)
    top = check_table(source, "", raw, TOP_FIELDS)
    scene_id = scene_name(source, name if name is not None else top["name"])
    render = RenderSettings(**check_table(source, "render.", top["render"], RENDER_FIELDS))
    if not render.variant.strip():
        raise ConfigError(source, "render.variant", "must be a Mitsuba variant name or 'auto' (got '')")
    if render.depth_map and "exr" not in render.outputs:
        raise ConfigError(source, "render.outputs", "must include 'exr' with depth_map = true (the depth is "
                                                    "the EXR's Z channel)")
    camera = build_camera(source, check_table(source, "camera.", top["camera"], CAMERA_FIELDS), base_dir)
    objects = [check_object(source, i, o, base_dir)
               for i, o in enumerate(_list_of_tables(source, "objects", top["objects"]))]
    lights = [check_light(source, i, o, base_dir)
              for i, o in enumerate(_list_of_tables(source, "lights", top["lights"]))]
    _check_one_environment(source, lights)
    base = None
    if top["base"]:
        base = resolve_file(source, "base", top["base"], base_dir, (".xml",))
        check_xml(base, source, "base")  # plugin types, includes, files: before Mitsuba reads it
    if not objects and not lights and base is None:
        raise ConfigError(source, "objects", "the scene is empty: add [[objects]], [[lights]] or a base XML")
    lens = sensor = diffraction = None
    # [lens.diffraction] is no lens effect (scene.diffraction, lenssim.diffraction.config); the
    # other [lens] keys are (scene.lens), and a lens system has those from its prescription
    lens_effects = ({k: v for k, v in top["lens"].items() if k != "diffraction"} if isinstance(top["lens"], dict)
                    else top["lens"])
    if isinstance(top["lens"], dict) and top["lens"].get("diffraction") is not None:
        from lenssim.diffraction.config import diffraction_from_dict

        diffraction = diffraction_from_dict(top["lens"]["diffraction"], source)
    if lens_effects and camera.model == "lens":
        section = next(iter(lens_effects)) if isinstance(lens_effects, dict) else ""
        raise ConfigError(source, f"lens.{section}".rstrip("."),
                          "does not apply to model 'lens': the lens system's distortion, colour and vignetting "
                          "come from its prescription (camera.lens_file); remove the [lens] table")
    if lens_effects:
        from lenssim.lens.config import lens_from_dict

        lens = lens_from_dict(top["lens"], source)
        if lens.mechanical is not None and camera.model != "thinlens":
            raise ConfigError(source, "lens.vignetting.mechanical",
                              f"needs the thinlens model: the stop clips the lens aperture (model is {camera.model!r})")
    if top["sensor"]:
        from lenssim.sensor.config import sensor_from_dict

        sensor = sensor_from_dict(top["sensor"], source, base_dir)
    camera, sensor = _with_motion(source, top["camera"], camera, sensor, top["sensor"], base_dir)
    for i, o in enumerate(objects):
        if o["velocity_m_s"] is not None and any(o["velocity_m_s"]):
            if camera.shutter is None:
                raise ConfigError(source, f"objects[{i}].velocity_m_s", "needs [camera.shutter] (the exposure during "
                                                                        "which it moves)")
    return Scene(name=scene_id, source=source, base_dir=base_dir,
                 camera=camera, render=render, objects=objects, lights=lights, base=base,
                 lens=lens, sensor=sensor, truth=check_truth(source, top["truth"]), raw=copy.deepcopy(raw),
                 diffraction=diffraction)


def scene_name(source: str, given: str | None) -> str:
    """The scene's name (the stem of its output files): ``given`` (even ``""``), else (None) the
    scene file's stem (the text inside the brackets of an in-memory source such as ``<dict>``);
    refused unless it is a plain file stem (:func:`lenssim.names.check_file_stem`)."""
    if given is not None:
        return check_file_stem(given, source, "name")
    stem = source[1:-1] if source.startswith("<") and source.endswith(">") else Path(source).stem
    problem = file_stem_problem(stem)
    if problem:
        raise ConfigError(source, "name", f"the default name (the file's stem) {problem}"
                                          "; set name = \"...\" in the file or rename it")
    return stem


def _list_of_tables(source, key, value) -> list[dict]:
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(source, key, f"must be an array of tables ([[{key}]]), got {value!r}")
    return value


def resolve_image(source, key, value, base_dir: Path) -> Path:
    """:func:`~lenssim.inputfile.resolve_file` for a texture or an environment map, whose header
    must be one Mitsuba can read (:func:`lenssim.imagefile.image_problem`): refused here, before
    any render."""
    from lenssim.imagefile import image_problem

    path = resolve_file(source, key, value, base_dir, IMAGE_SUFFIXES)
    problem = image_problem(path)
    if problem:
        raise ConfigError(source, key, f"{path} {problem}")
    return path


# -- camera: the unit boundary ----------------------------------------------------------------
def _pitch(source, c, width, height) -> tuple[float, float] | None:
    given = [k for k in ("pixel_pitch_um", "sensor_width_mm") if c[k] is not None]
    if len(given) > 1:
        raise ConfigError(source, "camera.pixel_pitch_um", "give either pixel_pitch_um or sensor_width_mm, not both")
    if c["pixel_pitch_um"] is not None:
        p = c["pixel_pitch_um"]
        px, py = (p, p) if not isinstance(p, list) else p
        return px * 1e-6, py * 1e-6
    if c["sensor_width_mm"] is not None:
        px = c["sensor_width_mm"] * 1e-3 / width
        py = c["sensor_height_mm"] * 1e-3 / height if c["sensor_height_mm"] else px
        return px, py
    if c["sensor_height_mm"] is not None:
        raise ConfigError(source, "camera.sensor_height_mm", "needs sensor_width_mm too")
    return None


def _pose(source, c, prefix: str = "camera.") -> tuple[np.ndarray, np.ndarray]:
    """(R, t), world → camera, of a table with position/look_at/up or rotation/translation
    (the camera's, or a keyframe's: ``prefix`` names it in messages)."""
    by_look = c["position"] is not None or c["look_at"] is not None
    by_rt = c["rotation"] is not None or c["translation"] is not None
    if by_look and by_rt:
        raise ConfigError(source, f"{prefix}rotation",
                          "give the pose either by position/look_at/up or by rotation/translation, not both")
    if by_rt:
        if c["rotation"] is None or c["translation"] is None:
            raise ConfigError(source, f"{prefix}rotation", "rotation and translation go together")
        try:
            r = frames.check_rotation(c["rotation"])
        except ValueError as exc:
            raise ConfigError(source, f"{prefix}rotation", str(exc)) from None
        return r, np.asarray(c["translation"], np.float64)
    if c["position"] is None or c["look_at"] is None:
        raise ConfigError(source, f"{prefix}position",
                          "the pose is required: position + look_at (+ up), or rotation + translation")
    try:
        r = frames.rotation_look_at(c["position"], c["look_at"], c["up"])
    except frames.LookAtError as exc:
        raise ConfigError(source, f"{prefix}{exc.argument}", str(exc)) from None
    return r, frames.translation_from_position(r, c["position"])


def build_camera(source: str, c: dict, base_dir: Path = Path(".")) -> Camera:
    """Turn a validated ``[camera]`` table into a :class:`Camera` (SI units); ``base_dir``: the
    scene file's folder (a lens file is relative to it)."""
    model = c["model"]
    width, height = c["resolution"]
    pitch = _pitch(source, c, width, height)
    f = c["focal_length_mm"] * 1e-3 if c["focal_length_mm"] is not None else None
    rotation, translation = _pose(source, c)
    pinhole = _pinhole_diameter(source, c, model, f)
    if model == "lens":
        return _lens_camera(source, c, base_dir, pitch, rotation, translation)
    if c["lens_file"] is not None:
        raise ConfigError(source, "camera.lens_file", f"needs camera.model = \"lens\" (model is {model!r})")
    direct_k = c["fx_px"] is not None or c["fy_px"] is not None
    if c["fy_px"] is not None and c["fx_px"] is None:
        raise ConfigError(source, "camera.fy_px", "needs fx_px too")
    if c["principal_point_px"] is not None and (c["cx_px"] is not None or c["cy_px"] is not None):
        raise ConfigError(source, "camera.cx_px", "give principal_point_px or cx_px/cy_px, not both")
    cx, cy = centred_principal_point(width, height)
    if c["principal_point_px"] is not None:
        cx, cy = c["principal_point_px"]
    cx = c["cx_px"] if c["cx_px"] is not None else cx
    cy = c["cy_px"] if c["cy_px"] is not None else cy
    if direct_k and pitch is not None:
        raise ConfigError(source, "camera.fx_px", "K given directly: leave out pixel_pitch_um / sensor_width_mm "
                                                  "(the pitch follows from the focal length and fx)")

    def need(key, why):
        if c[key] is None:
            raise ConfigError(source, f"camera.{key}", f"is required {why}")
        return c[key]

    f_number = c["f_number"]
    aperture = c["aperture_diameter_mm"] * 1e-3 if c["aperture_diameter_mm"] is not None else None
    if f_number is not None and aperture is not None:
        raise ConfigError(source, "camera.aperture_diameter_mm", "give f_number or aperture_diameter_mm, not both")
    focus = c["focus_distance_m"]
    sensor_distance = f
    if pinhole and f_number is None and aperture is None:
        f_number = f / pinhole  # the opening is the aperture (radiometry): N = z'/d
    if model == "thinlens":
        f = need("focal_length_mm", "for the thin lens") * 1e-3
        focus = need("focus_distance_m", "for the thin lens")
        if focus <= f:
            raise ConfigError(source, "camera.focus_distance_m",
                              f"must be greater than the focal length ({f:g} m): "
                              f"nothing closer can be focused (got {focus:g})")
        if f_number is None and aperture is None:
            raise ConfigError(source, "camera.f_number", "is required for the thin lens (or aperture_diameter_mm)")
        aperture = aperture if aperture is not None else f / f_number
        if aperture > 1e3:
            raise ConfigError(source, "camera.f_number", f"gives an aperture f/N of {aperture:g} m (at most 1000 m)")
        f_number = f / aperture
        sensor_distance = thinlens.sensor_distance(f, focus)
        blades = c["aperture_blades"]
        if blades in (1, 2):
            raise ConfigError(source, "camera.aperture_blades", f"must be 0 (circular) or >= 3 (got {blades:d})")
    else:
        # focus_distance_m, aperture_blades and aperture_rotation_deg describe a lens aperture
        # and are ignored by the other models (so `--set camera.model=pinhole` works on a
        # thin-lens scene); f_number stays: it is the pinhole's aperture ratio (radiometry).
        if aperture is not None and f is not None:
            f_number = f / aperture
        c = dict(c, aperture_blades=0, aperture_rotation_deg=0.0)

    affine_scale = None
    reference_depth = None
    if model == "orthographic":
        if c["magnification"] is not None and c["view_width_m"] is not None:
            raise ConfigError(source, "camera.view_width_m", "give magnification or view_width_m, not both")
        if c["view_width_m"] is not None:
            mx = width / c["view_width_m"]
            ratio = pitch[0] / pitch[1] if pitch else 1.0
            affine_scale = (mx, mx * ratio)
        elif c["magnification"] is not None:
            if pitch is None:
                raise ConfigError(source, "camera.magnification", "needs pixel_pitch_um or sensor_width_mm")
            affine_scale = (c["magnification"] / pitch[0], c["magnification"] / pitch[1])
        else:
            raise ConfigError(source, "camera.view_width_m",
                              "is required for the orthographic model (or magnification)")
        K = intrinsics_matrix(affine_scale[0], affine_scale[1], cx, cy, c["skew_px"])
        return Camera(model, width, height, K, rotation, translation, focal_length_m=f, pixel_pitch_m=pitch,
                      f_number=f_number, aperture_diameter_m=aperture, affine_scale=affine_scale)

    # perspective-like K (pinhole, thin lens, weak perspective)
    if direct_k:
        fx = c["fx_px"]
        fy = c["fy_px"] if c["fy_px"] is not None else fx
        if sensor_distance is not None:
            pitch = (sensor_distance / fx, sensor_distance / fy)
    else:
        if f is None:
            raise ConfigError(source, "camera.focal_length_mm", "is required (or give K by fx_px, fy_px)")
        if pitch is None:
            raise ConfigError(source, "camera.sensor_width_mm", "is required with focal_length_mm (or pixel_pitch_um)")
        fx, fy = sensor_distance / pitch[0], sensor_distance / pitch[1]
        lo, hi = FOCAL_PX["min"], FOCAL_PX["max"]
        if not (lo <= fx <= hi and lo <= fy <= hi):
            raise ConfigError(source, "camera.focal_length_mm", f"over the pixel pitch gives fx = {fx:g} px, fy = "
                                                                f"{fy:g} px; allowed: {lo:g} .. {hi:g} px")
    K = intrinsics_matrix(fx, fy, cx, cy, c["skew_px"])
    if model == "weak_perspective":
        reference_depth = need("reference_depth_m", "for weak perspective (Z0, the reference depth)")
        affine_scale = (fx / reference_depth, fy / reference_depth)
    elif c["reference_depth_m"] is not None:
        raise ConfigError(source, "camera.reference_depth_m", f"only applies to weak_perspective (model is {model!r})")
    return Camera(model, width, height, K, rotation, translation, focal_length_m=f, pixel_pitch_m=pitch,
                  f_number=f_number, aperture_diameter_m=aperture if model == "thinlens" or aperture else aperture,
                  focus_distance_m=focus if model == "thinlens" else None,
                  sensor_distance_m=sensor_distance, aperture_blades=c["aperture_blades"],
                  aperture_rotation_rad=math.radians(c["aperture_rotation_deg"]),
                  reference_depth_m=reference_depth, affine_scale=affine_scale, pinhole_diameter_m=pinhole)


def _pinhole_diameter(source, c, model, sensor_distance) -> float:
    """``camera.pinhole_diameter_mm`` in metres (0: the ideal pinhole). A finite opening is a
    pinhole's only (a lens has its aperture) and needs the physical pinhole-to-sensor distance z'
    (``focal_length_mm``): its blur d·(1 + z'/z) and the rays' spread a/z' depend on it."""
    d_mm = c.get("pinhole_diameter_mm") or 0.0
    if not d_mm:
        return 0.0
    if not math.isfinite(d_mm):
        raise ConfigError(source, "camera.pinhole_diameter_mm", f"must be a finite number of mm (got {d_mm})")
    if model != "pinhole":
        raise ConfigError(source, "camera.pinhole_diameter_mm", f"only applies to the pinhole model (model is "
                                                                f"{model!r}; a lens's opening is f_number or "
                                                                "aperture_diameter_mm)")
    if sensor_distance is None:
        raise ConfigError(source, "camera.pinhole_diameter_mm", "needs focal_length_mm (the pinhole-to-sensor "
                                                                "distance z'), also when K is given by fx_px")
    return d_mm * 1e-3


def _with_motion(source, raw_camera, camera, sensor, raw_sensor, base_dir):
    """The camera with its ``[camera.shutter]`` and ``[camera.motion]`` (lenssim.motion), and the
    sensor with the shutter's exposure (one exposure: both files' values must agree)."""
    shutter_table, motion_table = raw_camera.get("shutter"), raw_camera.get("motion")
    if shutter_table is None and motion_table is None:
        return camera, sensor
    from lenssim.motion.config import check_window, motion_from_dict, shutter_from_dict

    given = raw_sensor.get("exposure_ms") if isinstance(raw_sensor, dict) else None
    if shutter_table is None:
        raise ConfigError(source, "camera.shutter", "is required with camera.motion (the exposure: type and "
                                                    "exposure_ms)")
    shutter = shutter_from_dict(source, shutter_table, camera.width, camera.height,
                                None if given is None else float(given))
    if sensor is not None and given is None:
        sensor = dataclasses.replace(sensor, exposure_s=shutter.exposure_s)
    motion = None
    if motion_table is not None:
        motion = motion_from_dict(source, motion_table, base_dir, camera.rotation, camera.translation, _pose)
        check_window(source, motion, shutter.window_s(camera.width, camera.height))
    return dataclasses.replace(camera, shutter=shutter, motion=motion), sensor


def _lens_camera(source, c, base_dir, pitch, rotation, translation) -> Camera:
    """model = "lens": the prescription in ``camera.lens_file``, focused (lenssim.lenssystem)."""
    from lenssim.lenssystem.camera import scene_camera
    from lenssim.lenssystem.readers import READERS, load_lens

    suffixes = tuple(READERS)

    if c["lens_file"] is None:
        raise ConfigError(source, "camera.lens_file", "is required for model 'lens' (a prescription: "
                                                      f"{', '.join(suffixes)}; see lenses/README.md)")
    width, height = c["resolution"]
    path = resolve_file(source, "camera.lens_file", c["lens_file"], base_dir, suffixes)
    cx, cy = centred_principal_point(width, height)
    if c["principal_point_px"] is not None:
        cx, cy = c["principal_point_px"]
    cx = c["cx_px"] if c["cx_px"] is not None else cx
    cy = c["cy_px"] if c["cy_px"] is not None else cy
    prescription = load_lens(path, source=c["lens_file"])
    return scene_camera(source, c, prescription, width, height, pitch, (cx, cy), rotation, translation)


# -- objects, materials, lights ---------------------------------------------------------------
def check_spectrum(source, key, value, base_dir):
    """A spectrum value: a number, [r, g, b], or a texture table (checkerboard, bitmap)."""
    if not isinstance(value, dict):
        return value
    kind = value.get("type")
    if not isinstance(kind, str) or kind not in TEXTURE_FIELDS:
        raise ConfigError(source, f"{key}.type",
                          f"must be one of {', '.join(map(repr, TEXTURE_FIELDS))} (got {kind!r})")
    tex = check_table(source, f"{key}.", value, TEXTURE_FIELDS[kind])
    for k in ("color0", "color1"):
        if k in tex and isinstance(tex[k], dict):
            raise ConfigError(source, f"{key}.{k}", "must be a number or [r, g, b]")
    if kind == "bitmap":
        tex["file"] = str(resolve_image(source, f"{key}.file", tex["file"], base_dir))
    return tex


@functools.lru_cache(maxsize=1)
def conductor_names() -> tuple[str, ...]:
    """The conductor names Mitsuba has data for (``mitsuba/data/ior/<name>.eta.spd``) and ``"none"``
    (a perfect mirror); () when its data folder is not found (Mitsuba checks the name itself then)."""
    spec = importlib.util.find_spec("mitsuba")
    folders = list(spec.submodule_search_locations or []) if spec else []
    if spec is not None and spec.origin:
        # once imported, mitsuba is its alias extension module: no search locations, the same folder
        folders.append(str(Path(spec.origin).parent))
    for folder in folders:
        names = sorted(p.name[: -len(".eta.spd")] for p in (Path(folder) / "data" / "ior").glob("*.eta.spd"))
        if names:
            return (*names, "none")
    return ()


def check_material(source, key, table, base_dir) -> dict:
    table = dict(table)
    kind = table.pop("type", "diffuse")
    twosided = table.pop("twosided", None)
    if not isinstance(kind, str) or kind not in MATERIAL_FIELDS:
        raise ConfigError(source, f"{key}.type", f"must be one of {', '.join(map(repr, MATERIAL_FIELDS))}"
                                                 f"{suggest(str(kind), MATERIAL_FIELDS)} (got {kind!r})")
    if twosided is not None and not isinstance(twosided, bool):
        raise ConfigError(source, f"{key}.twosided", "must be true or false")
    out = check_table(source, f"{key}.", table, MATERIAL_FIELDS[kind])
    metals = conductor_names()
    if "material" in out and metals and out["material"] not in metals:
        raise ConfigError(source, f"{key}.material", f"unknown conductor{suggest(out['material'], metals)} "
                                                     f"(got {out['material']!r}; Mitsuba's list: {', '.join(metals)})")
    for k, field in MATERIAL_FIELDS[kind].items():
        if field.kind == "spectrum":
            out[k] = check_spectrum(source, f"{key}.{k}", out[k], base_dir)
    out["type"] = kind
    out["twosided"] = bool(twosided) if twosided is not None else kind in ("diffuse", "plastic", "roughplastic",
                                                                           "conductor", "roughconductor")
    return out


def _check_not_degenerate(source, key, o) -> None:
    """Refuse a shape with no extent: a scale component 0 (or below
    :data:`~lenssim.scene_keys.MIN_SIZE_M`, or above :data:`~lenssim.scene_keys.MAX_COORD_M`), a
    cylinder whose p0 equals p1, a sphere or cylinder whose radius times its scale is below
    :data:`~lenssim.scene_keys.MIN_SIZE_M` (Mitsuba warns and draws nothing, a mesh's normals
    cannot be transformed)."""
    scale = o["scale"]
    factors = [1.0, 1.0, 1.0] if scale is None else (scale if isinstance(scale, list) else [scale] * 3)
    for i, v in enumerate(factors):
        if not MIN_SIZE_M <= abs(v) <= MAX_COORD_M:
            where = f"{key}.scale" + (f"[{i}]" if isinstance(scale, list) else "")
            what = "0 flattens the shape" if v == 0 else f"{v!r} is out of range"
            raise ConfigError(source, where, f"{what} (allowed: {MIN_SIZE_M:g} <= |scale| <= {MAX_COORD_M:g}; "
                                             "negative mirrors)")
    smallest = min(abs(v) for v in factors)
    if o["type"] in ("sphere", "cylinder"):
        radius = 1.0 if o["radius"] is None else o["radius"]
        if radius * smallest < MIN_SIZE_M:
            raise ConfigError(source, f"{key}.radius", f"radius × scale = {radius * smallest:g} m is below "
                                                      f"{MIN_SIZE_M:g} m: the shape is degenerate")
    if o["type"] == "cylinder" and o["p0"] is not None:
        length = float(np.linalg.norm(np.subtract(o["p1"], o["p0"])))
        if length * smallest < MIN_SIZE_M:
            raise ConfigError(source, f"{key}.p1", f"is {length:g} m from p0 (scaled {length * smallest:g} m): the "
                                                  f"cylinder has no length (at least {MIN_SIZE_M:g} m)")


def check_object(source, index, table, base_dir) -> dict:
    key = f"objects[{index}]"
    o = check_table(source, f"{key}.", table, OBJECT_FIELDS)
    kind = o["type"]
    if kind == "mesh":
        if not o["file"]:
            raise ConfigError(source, f"{key}.file", "is required for a mesh")
        o["file"] = str(resolve_file(source, f"{key}.file", o["file"], base_dir, MESH_SUFFIXES))
    elif o["file"]:
        raise ConfigError(source, f"{key}.file", f"only applies to meshes (type is {kind!r})")
    if kind == "cylinder" and (o["p0"] is None) != (o["p1"] is None):
        raise ConfigError(source, f"{key}.p1", "p0 and p1 go together")
    if kind not in ("sphere", "cylinder") and (o["radius"] is not None or o["center"] is not None):
        raise ConfigError(source, f"{key}.radius",
                          f"radius/center only apply to spheres and cylinders (type is {kind!r})")
    _check_not_degenerate(source, key, o)
    o["material"] = check_material(source, f"{key}.material", o["material"], base_dir)
    if o["emitter"] is not None:
        em = check_table(source, f"{key}.emitter.", o["emitter"], EMITTER_FIELDS)
        if isinstance(em["radiance"], dict):
            raise ConfigError(source, f"{key}.emitter.radiance", "must be a number or [r, g, b]")
        o["emitter"] = em
    return o


ENVIRONMENT_LIGHTS = ("constant", "envmap")


def _check_one_environment(source, lights) -> None:
    """Mitsuba takes at most one environment emitter per scene (constant or envmap)."""
    envs = [i for i, light in enumerate(lights) if light["type"] in ENVIRONMENT_LIGHTS]
    if len(envs) > 1:
        raise ConfigError(source, f"lights[{envs[1]}].type", f"a second environment light (lights[{envs[0]}] is "
                                                             f"{lights[envs[0]]['type']!r}): a scene takes at most "
                                                             "one constant or envmap light")


def check_light(source, index, table, base_dir) -> dict:
    key = f"lights[{index}]"
    table = dict(table)
    kind = table.pop("type", None)
    if not isinstance(kind, str) or kind not in LIGHT_FIELDS:
        raise ConfigError(source, f"{key}.type", f"must be one of {', '.join(map(repr, LIGHT_FIELDS))} (got {kind!r})")
    out = check_table(source, f"{key}.", table, LIGHT_FIELDS[kind])
    for k, field in LIGHT_FIELDS[kind].items():
        if field.kind == "spectrum" and isinstance(out[k], dict):
            raise ConfigError(source, f"{key}.{k}", "must be a number or [r, g, b]")
    if kind == "envmap":
        out["file"] = str(resolve_image(source, f"{key}.file", out["file"], base_dir))
    if kind == "directional" and not np.any(out["direction"]):
        raise ConfigError(source, f"{key}.direction", "must not be zero")
    if kind == "spot":
        try:
            frames.rotation_look_at(out["position"], out["look_at"], out["up"])
        except frames.LookAtError as exc:
            raise ConfigError(source, f"{key}.{exc.argument}", str(exc)) from None
    out["type"] = kind
    return out


# -- overrides --------------------------------------------------------------------------------
#: Sections whose keys are typed from the scene's schema tree (lenssim.scene_schema).
_TREE_SECTIONS = ("lens", "sensor", "calib")


def _field_for(path: list[str], raw: dict) -> Field | None:
    """The schema Field of a dotted path (a ``--set`` key), or None when the path names no key:
    the lens, sensor and calib keys from :func:`lenssim.scene_schema.field_at`, list items
    (objects, lights) by index and by the type the item has in ``raw``."""
    head = path[0]
    if head in _TREE_SECTIONS and len(path) > 1:
        from lenssim.scene_schema import field_at

        return field_at(path)
    if len(path) == 1:
        return TOP_FIELDS.get(head)
    if head == "render":
        return RENDER_FIELDS.get(path[1]) if len(path) == 2 else None
    if head == "camera":
        if len(path) == 3 and path[1] in ("motion", "shutter"):  # camera.shutter.exposure_ms
            return (MOTION_FIELDS if path[1] == "motion" else SHUTTER_FIELDS).get(path[2])
        if len(path) == 5 and path[1:3] == ["motion", "keyframes"] and path[3].isdigit():
            from lenssim.motion.config import KEYFRAME_FIELDS

            return KEYFRAME_FIELDS.get(path[4])
        return CAMERA_FIELDS.get(path[1]) if len(path) == 2 else None
    if head == "truth":
        return TRUTH_FIELDS.get(path[1]) if len(path) == 2 else None
    if head in ("objects", "lights"):
        if len(path) < 3 or not path[1].isdigit():
            return None
        items = raw.get(head)
        items = [items] if isinstance(items, dict) else items if isinstance(items, list) else []
        idx = int(path[1])
        item = items[idx] if idx < len(items) and isinstance(items[idx], dict) else {}
        if head == "objects":
            if len(path) == 3:
                return OBJECT_FIELDS.get(path[2])
            if path[2] == "material" and len(path) == 4:
                mat = item.get("material")
                mat = mat.get("type", "diffuse") if isinstance(mat, dict) else "diffuse"
                fields = MATERIAL_FIELDS.get(mat, {}) if isinstance(mat, str) else {}
                return fields.get(path[3], {"type": Field("str"), "twosided": Field("bool")}.get(path[3]))
            if path[2] == "material" and len(path) == 5:  # a texture's key: objects.0.material.reflectance.scale
                mat = item.get("material")
                tex = mat.get(path[3]) if isinstance(mat, dict) else None
                kind = tex.get("type") if isinstance(tex, dict) else None
                return TEXTURE_FIELDS[kind].get(path[4]) if isinstance(kind, str) and kind in TEXTURE_FIELDS else None
            if path[2] == "emitter" and len(path) == 4:
                return EMITTER_FIELDS.get(path[3])
            return None
        if len(path) != 3:
            return None
        if path[2] == "type":
            return Field("str")
        kind = item.get("type")
        return LIGHT_FIELDS.get(kind, {}).get(path[2]) if isinstance(kind, str) else None
    return None


def _valid_children(parent: list[str]) -> dict:
    """Valid keys under the table at ``parent`` (a dotted path as a list)."""
    if not parent:
        return TOP_FIELDS
    if parent[0] in _TREE_SECTIONS:
        from lenssim.scene_schema import keys_at

        return keys_at(parent)
    if len(parent) == 1:
        return {"render": RENDER_FIELDS, "camera": CAMERA_FIELDS, "truth": TRUTH_FIELDS}.get(parent[0], {})
    return {}


def _tree_key_error(path: list[str], key: str) -> None:
    """Raise the error of a lens/sensor/calib ``key`` that names no Field: the first part that is
    not a key of its table (UnknownKeyError, named up to that part), or a part below a value that
    is not a table (KeyPathError)."""
    from lenssim.scene_schema import field_at, keys_at

    for i in range(1, len(path)):
        if field_at(path[: i + 1]) is None:
            parent = field_at(path[:i])
            if parent is not None and parent.kind == "table_list":
                raise KeyPathError("--set", key, f"{'.'.join(path[:i])} is a list: address its items by index "
                                                 f"(e.g. {'.'.join(path[:i])}.0.{path[-1]})")
            valid = keys_at(path[:i])
            if valid:
                raise unknown_key_error("--set", ".".join(path[:i]) + ".", path[i], valid)
            raise KeyPathError("--set", key, f"{'.'.join(path[:i])} is not a table")


def apply_overrides(raw: dict, overrides, source: str = "--set") -> dict:
    """Apply ``key.path=value`` strings (``--set``) to the raw scene dict in place, each value
    read by the schema's kind for its key (:func:`lenssim.schema.parse_override`)."""
    for item in overrides or []:
        if "=" not in item:
            raise KeyPathError("--set", item, "expected KEY=VALUE, e.g. camera.f_number=2.8")
        key, text = item.split("=", 1)
        _set_value(raw, key.strip(), text, parse=True)
    return raw


def apply_values(raw: dict, values: dict) -> dict:
    """Apply typed values (dotted key → a value as TOML would give it, e.g. a sweep frame's
    parameters) to the raw scene dict in place: the same keys and checks as ``--set``, with no
    text in between. Errors name the key as ``--set`` errors do (source ``--set``)."""
    for key, value in values.items():
        _set_value(raw, str(key).strip(), value, parse=False)
    return raw


def _set_value(raw: dict, key: str, value, parse: bool) -> None:
    """One ``--set`` assignment: resolve the dotted ``key`` against the schema, read ``value``
    (text when ``parse``, else an already typed value), check it, and store it in ``raw``."""
    path = [p for p in key.split(".") if p]
    if not path:
        raise KeyPathError("--set", key, "empty key")
    if path[0] not in TOP_FIELDS:
        raise unknown_key_error("--set", "", path[0], TOP_FIELDS)
    field = _field_for(path, raw)
    if field is None and path[0] in _TREE_SECTIONS:
        _tree_key_error(path, key)
    if field is None:
        parent = _valid_children(path[:-1])
        if parent:
            raise unknown_key_error("--set", ".".join(path[:-1]) + ".", path[-1], parent)
        raise KeyPathError("--set", key, "not a settable key (objects and lights are addressed as "
                                         "objects.<index>.<key>, e.g. objects.0.position)")
    if parse:
        value = parse_override(value, field, key)
    value = check_value("--set", key, value, field)
    if path[0] in ("objects", "lights") and isinstance(raw.get(path[0]), dict):
        raw[path[0]] = [raw[path[0]]]  # one table written as [objects] is the list of that one
    node: Any = raw
    for i, part in enumerate(path[:-1]):
        if isinstance(node, list):
            if not part.isdigit():
                raise KeyPathError("--set", key, f"{'.'.join(path[:i])} is a list: address its items by "
                                                 "index (e.g. objects.0.position)")
            idx = int(part)
            if idx >= len(node):
                raise KeyPathError("--set", key, f"index {idx} out of range ({len(node)} items)")
            node = node[idx]
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise KeyPathError("--set", key, f"{'.'.join(path[: i + 1])} is not a table")
    if isinstance(node, list):
        raise KeyPathError("--set", key, "cannot replace a whole item of a list")
    node[path[-1]] = value
