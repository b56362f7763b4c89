"""``--set`` types every key the same way: each settable key of every section (lens, sensor and
calib included) has its schema Field, and a value given as text is read by that Field's kind."""

from __future__ import annotations

import copy

import pytest

from lenssim import scene as scene_mod
from lenssim.base.errors import ConfigError, KeyPathError, RangeError, TypeMismatchError, UnknownKeyError
from lenssim.scene import keys, overrides
from lenssim.scene.tree import scene_fields

RAW = {"camera": {"resolution": [8, 8]}, "calib": {"rig": [{"name": "right"}]}}


def leaves(fields: dict, prefix=()):
    """(dotted path as a list, Field) of every key below a table's fields; list items as index 0,
    the keys of every variant of a table."""
    for key, field in fields.items():
        path = [*prefix, key]
        yield path, field
        if field.kind == "table_list" and field.fields is not None:
            yield from leaves(field.fields, (*path, "0"))
        elif field.kind in ("table", "switch_table"):
            children = (
                field.fields
                if field.fields is not None
                else field.variants.all_fields()
                if field.variants is not None
                else {}
            )
            yield from leaves(children, tuple(path))


SECTIONS = ("render", "camera", "truth", "lens", "sensor", "calib")
TREE_KEYS = [(p, f) for p, f in leaves(scene_fields()) if p[0] in SECTIONS]


def test_the_tree_covers_every_section():
    heads = {p[0] for p, _ in TREE_KEYS}
    assert heads == set(SECTIONS)
    assert len(TREE_KEYS) > 150  # every key of render, camera, truth, lens, sensor and calib


@pytest.mark.parametrize("path,field", TREE_KEYS, ids=[".".join(p) for p, _ in TREE_KEYS])
def test_every_key_has_its_field(path, field):
    got = overrides._field_for(path, copy.deepcopy(RAW))
    assert got is not None, ".".join(path)
    assert (got.kind, got.default, got.min, got.max, got.unit) == (
        field.kind,
        field.default,
        field.min,
        field.max,
        field.unit,
    )


def test_items_of_objects_and_lights_have_their_fields():
    raw = {
        "objects": [
            {"type": "sphere", "material": {"type": t, "reflectance": {"type": "checkerboard"}}}
            for t in keys.MATERIAL_FIELDS
        ],
        "lights": [{"type": t} for t in keys.LIGHT_FIELDS],
    }
    for key in keys.OBJECT_FIELDS:
        assert overrides._field_for(["objects", "0", key], raw) is keys.OBJECT_FIELDS[key]
    for i, (kind, fields) in enumerate(keys.MATERIAL_FIELDS.items()):
        for key in [*fields, "type", "twosided"]:
            assert overrides._field_for(["objects", str(i), "material", key], raw) is not None, (kind, key)
    for key in keys.TEXTURE_FIELDS["checkerboard"]:
        assert overrides._field_for(["objects", "0", "material", "reflectance", key], raw) is not None
    for key in keys.EMITTER_FIELDS:
        assert overrides._field_for(["objects", "0", "emitter", key], raw) is keys.EMITTER_FIELDS[key]
    for i, (kind, fields) in enumerate(keys.LIGHT_FIELDS.items()):
        for key in [*fields, "type"]:
            assert overrides._field_for(["lights", str(i), key], raw) is not None, (kind, key)


@pytest.mark.parametrize(
    "item,where,value",
    [
        ("lens.distortion.k1=-0.1", ("lens", "distortion", "k1"), -0.1),
        ("lens.distortion.k1=1", ("lens", "distortion", "k1"), 1.0),  # an integer becomes the float it is
        ("lens.distortion.model=poly3", ("lens", "distortion", "model"), "poly3"),  # text needs no quotes
        ("lens.supersample=3", ("lens", "supersample"), 3),
        ("lens.chromatic.wavelengths_nm=600,500,450", ("lens", "chromatic", "wavelengths_nm"), [600.0, 500.0, 450.0]),
        ("lens.vignetting.optical=false", ("lens", "vignetting", "optical"), False),
        ("lens.vignetting.natural=true", ("lens", "vignetting", "natural"), True),
        ("sensor.preset=sony_icx285al", ("sensor", "preset"), "sony_icx285al"),
        ("sensor.read_noise_e=3", ("sensor", "read_noise_e"), 3.0),
        ("sensor.bit_depth=14", ("sensor", "bit_depth"), 14),
        ("sensor.stages.qe=false", ("sensor", "stages", "qe"), False),
        ("sensor.ptc.levels=10", ("sensor", "ptc", "levels"), 10),
        ("sensor.filter_curves.R=r.csv", ("sensor", "filter_curves", "R"), "r.csv"),
        ("calib.views=3", ("calib", "views"), 3),
        ("calib.target.type=charuco", ("calib", "target", "type"), "charuco"),
        ("calib.poses.distance_m=0.5,1.0", ("calib", "poses", "distance_m"), [0.5, 1.0]),
        ("calib.rig.0.position_m=[0.1,0,0]", ("calib", "rig", 0, "position_m"), [0.1, 0.0, 0.0]),
    ],
)
def test_set_reads_text_by_the_keys_kind(item, where, value):
    raw = copy.deepcopy(RAW)
    scene_mod.apply_overrides(raw, [item])
    node = raw
    for part in where:
        node = node[part]
    assert node == value and type(node) is type(value)


@pytest.mark.parametrize(
    "item,cls,key",
    [
        ("lens.distortion.k1=nan", RangeError, "lens.distortion.k1"),
        ("lens.distortion.k1=strong", TypeMismatchError, "lens.distortion.k1"),
        ("lens.supersample=2.0", TypeMismatchError, "lens.supersample"),
        ("lens.distortion.kk1=0.1", UnknownKeyError, "lens.distortion.kk1"),
        ("lens.distorsion.k1=0.1", UnknownKeyError, "lens.distorsion"),
        ("lens.mode.x=1", KeyPathError, "lens.mode.x"),
        ("sensor.full_well_e=-5", RangeError, "sensor.full_well_e"),
        ("sensor.bit_depth=40", RangeError, "sensor.bit_depth"),
        ("sensor.stages.qee=false", UnknownKeyError, "sensor.stages.qee"),
        ("calib.veiws=3", UnknownKeyError, "calib.veiws"),
        ("calib.target.cols=1", RangeError, "calib.target.cols"),
        ("calib.rig.x.name=a", KeyPathError, "calib.rig.x.name"),
    ],
)
def test_set_refuses_by_the_keys_field(item, cls, key):
    with pytest.raises(ConfigError) as err:
        scene_mod.apply_overrides(copy.deepcopy(RAW), [item])
    assert type(err.value) is cls and err.value.source == "--set" and err.value.key == key


def test_a_models_coefficient_may_come_before_the_model():
    """Variant keys are typed by name (any model's), the combination is checked at load."""
    raw = copy.deepcopy(RAW)
    scene_mod.apply_overrides(raw, ["lens.distortion.a=0.01", "lens.distortion.model=ptlens"])
    assert raw["lens"]["distortion"] == {"a": 0.01, "model": "ptlens"}


def test_calib_set_reaches_the_calib_settings(tmp_path):
    """`lenssim calib make --set calib.views=3` sets the calibration table (it was refused as no key)."""
    from lenssim.calib.dataset import read_calib_file

    path = tmp_path / "c.toml"
    path.write_text("[camera]\nresolution = [8, 8]\n[calib]\nviews = 20\n")
    raw, calib, _ = read_calib_file(path, ["calib.views=3", "calib.target.cols=7"])
    assert calib["views"] == 3 and calib["target"] == {"cols": 7} and "calib" not in raw
