"""The JSON Schema of scene and sweep files (``lenssim schema``), checked with the ``jsonschema``
package: it is a valid draft 2020-12 schema, every example scene and sweep passes it, and scenes
with one fault in a key's type, range, choices or name fail it as they fail the loader."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import jsonschema
import pytest
from test_config_errors import GOOD

from lenssim import scene as scene_mod
from lenssim.base.errors import ConfigError
from lenssim.cli import main
from lenssim.scene import keys

REPO = Path(__file__).resolve().parents[2]
SCENES = sorted((REPO / "scenes").glob("*.toml"))
SWEEPS = sorted((REPO / "sweeps").glob("*.toml"))

#: A valid scene with every section (no files needed).
BASE = {
    "name": "s",
    "render": {"spp": 1, "outputs": ["exr"], "exr_compression": "zip"},
    "camera": {**GOOD["camera"], "aperture_blades": 6, "position": [0.0, 0.5, -3.0]},  # test_config_errors' lens
    "objects": [
        {
            "type": "sphere",
            "radius": 0.3,
            "material": {
                "type": "diffuse",
                "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": [0.9, 0.8, 0.7], "scale": [4.0, 4.0]},
            },
        },
        {
            "type": "cube",
            "scale": [0.2, 0.3, 0.2],
            "material": {"type": "roughconductor", "material": "Au", "twosided": False},
            "emitter": {"radiance": [1.0, 2.0, 3.0]},
        },
        {"type": "cylinder", "p0": [0.0, 0.0, 0.0], "p1": [0.0, 1.0, 0.0], "radius": 0.1},
    ],
    "lights": [
        {"type": "constant", "radiance": 0.2},
        {"type": "spot", "position": [0.0, 2.0, -1.0], "look_at": [0.0, 0.0, 0.0], "intensity": [1, 2, 3]},
    ],
    "lens": {
        "mode": "warp",
        "supersample": 2,
        "distortion": {"model": "opencv", "k1": -0.05, "p2": 0.001},
        "chromatic": {"model": "axial", "n_d": 1.6, "wavelengths_nm": [620, 540, 460]},
        "vignetting": {"natural": True, "optical": {"k1": -0.2}, "mechanical": False},
    },
    "sensor": {"preset": "sony_icx285al", "exposure_ms": 5.0, "stages": {"prnu": False}, "ptc": {"levels": 10}},
    "calib": {
        "views": 3,
        "target": {"type": "circles", "cols": 5, "rows": 4},
        "poses": {"distance_m": [0.5, 1.0]},
        "rig": [{"name": "right", "position_m": [0.1, 0.0, 0.0]}],
    },
    "truth": {"directions": [[1.0, 1.0, 0.0]], "ground_normal": [0.0, 0.0, 1.0]},
}


@pytest.fixture(scope="module")
def schemas():
    """The two schemas as ``lenssim schema`` prints them."""
    import contextlib
    import io

    out = {}
    for name, args in (("scene", ["schema"]), ("sweep", ["schema", "--sweep"])):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(args) == 0
        out[name] = json.loads(buf.getvalue())
    return out


def validator(schema):
    return jsonschema.Draft202012Validator(schema)


def test_schemas_are_valid_draft_2020_12(schemas):
    for schema in schemas.values():
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert schema["additionalProperties"] is False
    assert set(schemas["scene"]["properties"]) == set(keys.TOP_FIELDS)
    assert schemas["scene"]["required"] == ["camera"]
    assert schemas["sweep"]["required"] == ["scene"]


def test_keys_carry_type_range_unit_default_and_doc(schemas):
    cam = schemas["scene"]["properties"]["camera"]["properties"]
    assert cam["focal_length_mm"] == {
        "type": "number",
        "exclusiveMinimum": 0.0,
        "maximum": 1e6,
        "description": "lens focal length f; unit: mm",
    }
    assert cam["model"]["enum"] == [
        "pinhole",
        "thinlens",
        "orthographic",
        "weak_perspective",
        "lens",
        "equirectangular",
    ]
    assert cam["model"]["default"] == "pinhole"
    spp = schemas["scene"]["properties"]["render"]["properties"]["spp"]
    assert spp == {
        "type": "integer",
        "minimum": 1,
        "maximum": 1 << 20,
        "description": "samples per pixel",
        "default": 16,
    }


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_example_scenes_pass(schemas, path):
    doc = tomllib.loads(path.read_text())
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator(schemas["scene"]).iter_errors(doc)]
    assert not errors


@pytest.mark.parametrize("path", SWEEPS, ids=[p.name for p in SWEEPS])
def test_example_sweeps_pass(schemas, path):
    doc = tomllib.loads(path.read_text())
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator(schemas["sweep"]).iter_errors(doc)]
    assert not errors


@pytest.mark.parametrize("cfa", ["none", "NONE", "rggb", "BGGR", "GrBg", "gbrg"])
def test_cfa_names_in_any_case_pass_both(schemas, tmp_path, cfa):
    doc = copy.deepcopy(BASE)
    doc["sensor"]["cfa"] = cfa
    scene_mod.from_dict(copy.deepcopy(doc), source="s.toml", base_dir=tmp_path)
    assert validator(schemas["scene"]).is_valid(doc)


def test_base_scene_passes_both(schemas, tmp_path):
    """The negative control of the bad cases below: the loader and the schema accept it."""
    scene_mod.from_dict(copy.deepcopy(BASE), source="s.toml", base_dir=tmp_path)
    assert validator(schemas["scene"]).is_valid(BASE)


def _set(doc, dotted, value):
    node = doc
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    if value is _DELETE:
        del node[parts[-1]]
    elif isinstance(node, list):
        node[int(parts[-1])] = value
    else:
        node[parts[-1]] = value


_DELETE = object()

#: (case, dotted key, value): one fault each, refused by the loader and by the schema.
BAD = [
    ("top-unknown", "camrea", {}),
    ("camera-missing", "camera", _DELETE),
    ("render-spp-zero", "render.spp", 0),
    ("render-spp-string", "render.spp", "16"),
    ("render-sampler-choice", "render.sampler", "sobol"),
    ("render-outputs-jpg", "render.outputs", ["exr", "jpg"]),
    ("render-outputs-twice", "render.outputs", ["exr", "exr"]),
    ("camera-unknown", "camera.focal_lenght_mm", 35.0),
    ("camera-resolution-short", "camera.resolution", [32]),
    ("camera-resolution-float", "camera.resolution", [32.5, 24]),
    ("camera-f-number-zero", "camera.f_number", 0.0),
    ("camera-model-choice", "camera.model", "fisheye"),
    ("camera-blades-many", "camera.aperture_blades", 65),
    ("object-unknown", "objects.0.radiuss", 1.0),
    ("object-type-missing", "objects.0.type", _DELETE),
    ("object-radius-negative", "objects.0.radius", -1.0),
    ("material-unknown-type", "objects.0.material.type", "glass"),
    ("material-key-of-other-type", "objects.0.material.alpha", 0.1),
    ("texture-unknown-key", "objects.0.material.reflectance.colour0", 0.1),
    ("emitter-texture", "objects.1.emitter.radiance", {"type": "checkerboard"}),
    ("twosided-string", "objects.1.material.twosided", "yes"),
    ("light-type-missing", "lights.0.type", _DELETE),
    ("light-key-of-other-type", "lights.0.look_at", [0.0, 0.0, 0.0]),
    ("spot-cutoff-over-90", "lights.1.cutoff_angle_deg", 91.0),
    ("truth-normal-short", "truth.ground_normal", [0.0, 1.0]),
    ("truth-unknown", "truth.horizon", True),
    ("lens-unknown", "lens.distorsion", {}),
    ("lens-mode-choice", "lens.mode", "ray"),
    ("lens-supersample-9", "lens.supersample", 9),
    ("lens-k1-string", "lens.distortion.k1", "0.1"),
    ("lens-key-of-other-model", "lens.distortion.a", 0.1),
    ("lens-model-choice", "lens.distortion.model", "brown"),
    ("lens-n-d-one", "lens.chromatic.n_d", 1.0),
    ("lens-wavelength-infrared", "lens.chromatic.wavelengths_nm", [620, 540, 2000]),
    ("lens-focus-channel", "lens.chromatic.focus_channel", "Y"),
    ("lens-optical-zero", "lens.vignetting.optical", 0),
    ("lens-optical-unknown", "lens.vignetting.optical.k4", 0.0),
    ("lens-mechanical-missing-distance", "lens.vignetting.mechanical", {"stop_diameter_mm": 20.0}),
    ("lens-natural-int", "lens.vignetting.natural", 1),
    ("sensor-unknown", "sensor.read_nois_e", 1.0),
    ("sensor-bit-depth-40", "sensor.bit_depth", 40),
    ("sensor-cfa-rgbw", "sensor.cfa", "RGBW"),
    ("sensor-fill-factor-over-one", "sensor.fill_factor", 1.5),
    ("sensor-stage-unknown", "sensor.stages.qee", True),
    ("sensor-stage-string", "sensor.stages.prnu", "no"),
    ("sensor-ptc-levels-two", "sensor.ptc.levels", 2),
    ("sensor-demosaic", "sensor.demosaic", "vng"),
    ("sensor-filter-channel", "sensor.filter_curves", {"X": "a.csv"}),
    ("calib-views-zero", "calib.views", 0),
    ("calib-target-type", "calib.target.type", "dots"),
    ("calib-rig-unknown", "calib.rig.0.offset", [0, 0, 0]),
]


@pytest.mark.parametrize("case,key,value", BAD, ids=[c[0] for c in BAD])
def test_bad_scenes_fail_loader_and_schema(schemas, tmp_path, case, key, value):
    doc = copy.deepcopy(BASE)
    _set(doc, key, value)
    assert not validator(schemas["scene"]).is_valid(doc)
    with pytest.raises(ConfigError):
        scene = scene_mod.from_dict(copy.deepcopy(doc), source="s.toml", base_dir=tmp_path)
        from lenssim.scene.calib_table import calib_settings

        calib_settings("s.toml", scene.raw.get("calib"))


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d.update(seeds="random"),
        lambda d: d.update(sweep="x"),
        lambda d: d.pop("scene"),
        lambda d: d["axes"][0].update(kind="cube"),
        lambda d: d["axes"][0].update(count=3),
        lambda d: d["axes"][0]["values"].update({"camera.f_number": []}),
        lambda d: d["axes"].append(
            {
                "kind": "random",
                "count": 0,
                "seed": 1,
                "values": {"camera.f_number": {"dist": "uniform", "low": 2.0, "high": 4.0}},
            }
        ),
        lambda d: d["axes"].append(
            {
                "kind": "random",
                "count": 2,
                "seed": 1,
                "values": {"camera.f_number": {"dist": "gauss", "mean": 2.0, "std": 4.0}},
            }
        ),
        lambda d: d["axes"].append(
            {"kind": "random", "count": 2, "seed": 1, "values": {"camera.f_number": {"dist": "normal", "mean": 2.0}}}
        ),
    ],
    ids=[
        "seeds",
        "unknown-top",
        "no-scene",
        "axis-kind",
        "grid-count",
        "grid-empty",
        "random-count-zero",
        "random-dist",
        "normal-no-std",
    ],
)
def test_bad_sweeps_fail_schema(schemas, edit):
    doc = tomllib.loads((REPO / "sweeps" / "checkerboard_poses.toml").read_text())
    assert validator(schemas["sweep"]).is_valid(doc)
    edit(doc)
    assert not validator(schemas["sweep"]).is_valid(doc)


def test_schema_indent_flag(capsys):
    assert main(["schema", "--indent", "0"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and json.loads(out)["title"] == "lenssim scene file"
    assert main(["schema", "--indent", "99"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("path", sorted((REPO / "lenssim" / "sensor" / "data").glob("*.toml")), ids=lambda p: p.name)
def test_shipped_sensor_files_pass_the_sensor_schema(schemas, path):
    doc = tomllib.loads(path.read_text())
    doc = doc.get("sensor", doc)
    sensor_schema = {**schemas["scene"]["properties"]["sensor"], "$defs": schemas["scene"]["$defs"]}
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator(sensor_schema).iter_errors(doc)]
    assert not errors
