"""Typed configuration errors: each kind of fault raises its own ConfigError subclass, carrying
the source and the dotted key, so code tells them apart by class (the batch engine), never by
the words of the message."""

from __future__ import annotations

import copy
import pickle

import pytest

from lenssim import scene as scene_mod
from lenssim.base.errors import (
    ChoiceError,
    ConfigError,
    KeyPathError,
    MissingKeyError,
    RangeError,
    TypeMismatchError,
    UnknownKeyError,
    UserError,
)
from lenssim.lens.config import lens_from_dict
from lenssim.sensor.config import sensor_from_dict

GOOD = {
    "render": {"spp": 1},
    "camera": {
        "model": "thinlens",
        "resolution": [32, 24],
        "focal_length_mm": 35.0,
        "sensor_width_mm": 36.0,
        "f_number": 4.0,
        "focus_distance_m": 2.0,
        "position": [0.0, 0.0, -2.0],
        "look_at": [0.0, 0.0, 0.0],
    },
    "objects": [{"type": "sphere", "radius": 0.5}],
    "lights": [{"type": "constant"}],
}


def load(edit=None, overrides=()):
    raw = copy.deepcopy(GOOD)
    if edit:
        edit(raw)
    scene_mod.apply_overrides(raw, list(overrides))
    return scene_mod.from_dict(raw, source="s.toml")


def test_good_scene_loads():
    assert load().camera.model == "thinlens"


@pytest.mark.parametrize(
    "edit,cls,source,key",
    [
        (lambda d: d.update(camra={}), UnknownKeyError, "s.toml", "camra"),
        (lambda d: d["camera"].update(focal_lenght_mm=35.0), UnknownKeyError, "s.toml", "camera.focal_lenght_mm"),
        (
            lambda d: d["objects"][0].update(material={"type": "diffuse", "alpha": 0.1}),
            UnknownKeyError,
            "s.toml",
            "objects[0].material.alpha",
        ),
        (lambda d: d["camera"].pop("resolution"), MissingKeyError, "s.toml", "camera.resolution"),
        (lambda d: d.pop("camera"), MissingKeyError, "s.toml", "camera"),
        (lambda d: d["render"].update(spp="16"), TypeMismatchError, "s.toml", "render.spp"),
        (lambda d: d["render"].update(spp=1.5), TypeMismatchError, "s.toml", "render.spp"),
        (lambda d: d["camera"].update(resolution=[32]), TypeMismatchError, "s.toml", "camera.resolution"),
        (lambda d: d.update(render=3), TypeMismatchError, "s.toml", "render"),
        (lambda d: d["render"].update(spp=0), RangeError, "s.toml", "render.spp"),
        (lambda d: d["camera"].update(f_number=float("nan")), RangeError, "s.toml", "camera.f_number"),
        (lambda d: d["camera"].update(position=[0.0, 1e300, 0.0]), RangeError, "s.toml", "camera.position[1]"),
        (lambda d: d["render"].update(sampler="sobol"), ChoiceError, "s.toml", "render.sampler"),
        (lambda d: d["render"].update(outputs=["exr", "jpg"]), ChoiceError, "s.toml", "render.outputs"),
        (lambda d: d["camera"].update(model="fisheye"), ChoiceError, "s.toml", "camera.model"),
    ],
)
def test_scene_faults_raise_their_class(edit, cls, source, key):
    with pytest.raises(ConfigError) as err:
        load(edit)
    assert type(err.value) is cls and err.value.source == source and err.value.key == key
    assert str(err.value).startswith(f"{source}: {key}: ")


@pytest.mark.parametrize(
    "item,cls,key",
    [
        ("camera.f_number", KeyPathError, "camera.f_number"),
        ("=5", KeyPathError, ""),
        ("objects.9.radius=1", KeyPathError, "objects.9.radius"),
        ("objects.x.radius=1", KeyPathError, "objects.x.radius"),
        ("objects.0=5", KeyPathError, "objects.0"),
        ("render.spp.x=1", KeyPathError, "render.spp.x"),
        ("camera.fxx_px=1", UnknownKeyError, "camera.fxx_px"),
        ("camra.x=1", UnknownKeyError, "camra"),
        ("camera.f_number=wide", TypeMismatchError, "camera.f_number"),
        ("camera.f_number=0", RangeError, "camera.f_number"),
        ("render.sampler=sobol", ChoiceError, "render.sampler"),
    ],
)
def test_set_faults_raise_their_class(item, cls, key):
    with pytest.raises(ConfigError) as err:
        load(overrides=[item])
    assert type(err.value) is cls and err.value.source == "--set" and err.value.key == key


def test_cross_key_faults_are_plain_config_errors():
    """Two values that contradict each other are no key's type, range or name."""
    with pytest.raises(ConfigError) as err:
        load(lambda d: d["camera"].update(focus_distance_m=0.01))
    assert type(err.value) is ConfigError and err.value.key == "camera.focus_distance_m"


def test_unknown_key_lists_the_valid_keys_and_suggests_one():
    with pytest.raises(UnknownKeyError) as err:
        load(lambda d: d["camera"].update(focal_lenght_mm=35.0))
    assert "focal_length_mm" in err.value.valid and "did you mean 'focal_length_mm'" in str(err.value)


@pytest.mark.parametrize(
    "table,key",
    [
        ({"distorsion": {}}, "lens.distorsion"),
        ({"distortion": {"model": "opencv", "kk1": 0.1}}, "lens.distortion.kk1"),
        ({"vignetting": {"natual": True}}, "lens.vignetting.natual"),
    ],
)
def test_lens_unknown_keys_are_unknown_key_errors(table, key):
    with pytest.raises(UnknownKeyError) as err:
        lens_from_dict(table, "s.toml")
    assert err.value.key == key and err.value.valid


@pytest.mark.parametrize(
    "table,key",
    [
        ({"preset": "sony_icx285al", "read_nois_e": 1.0}, "sensor.read_nois_e"),
        ({"preset": "sony_icx285al", "stages": {"qee": True}}, "sensor.stages.qee"),
    ],
)
def test_sensor_unknown_keys_are_unknown_key_errors(table, key):
    with pytest.raises(UnknownKeyError) as err:
        sensor_from_dict(table, "s.toml")
    assert err.value.key == key


def test_relocated_keeps_class_and_attributes():
    err = UnknownKeyError("a.toml", "camera.fxx", "unknown key (did you mean 'fx_px'?)", valid=("fx_px",))
    moved = err.relocated("sweep.toml", "set.camera.fxx")
    assert type(moved) is UnknownKeyError and moved.valid == ("fx_px",)
    assert str(moved) == "sweep.toml: set.camera.fxx: unknown key (did you mean 'fx_px'?)"
    assert str(err) == "a.toml: camera.fxx: unknown key (did you mean 'fx_px'?)"
    assert str(err.relocated(None, "--pattern-size", "bad")) == "--pattern-size: bad"


@pytest.mark.parametrize(
    "err",
    [ConfigError("a.toml", "k", "m"), RangeError("a", "b", "c\nd"), UnknownKeyError("a", "b", "c", valid=("x", "y"))],
)
def test_config_errors_pickle(err):
    """Errors cross process pools and Dask workers."""
    again = pickle.loads(pickle.dumps(err))
    assert type(again) is type(err) and str(again) == str(err) and again.__dict__ == err.__dict__


def test_every_class_is_a_user_error_with_exit_2():
    for cls in (UnknownKeyError, MissingKeyError, TypeMismatchError, RangeError, ChoiceError, KeyPathError):
        assert issubclass(cls, ConfigError) and issubclass(cls, UserError) and cls.exit_code == 2


@pytest.mark.parametrize(
    "text,cls,key",
    [
        ("scene = 3\n", TypeMismatchError, "scene"),
        ("", MissingKeyError, "scene"),
        ('scene = "s.toml"\naxis = 1\n', UnknownKeyError, "axis"),
        ('scene = "s.toml"\nseeds = "random"\n', ChoiceError, "seeds"),
        ('scene = "s.toml"\naxes = [3]\n', TypeMismatchError, "axes.0"),
        ('scene = "s.toml"\n[[axes]]\nvalues = {a = [1]}\n', MissingKeyError, "axes.0.kind"),
        ('scene = "s.toml"\n[[axes]]\nkind = "spiral"\n', ChoiceError, "axes.0.kind"),
        ('scene = "s.toml"\n[[axes]]\nkind = "grid"\ncount = 3\n', UnknownKeyError, "axes.0.count"),
        ('scene = "s.toml"\n[[axes]]\nkind = "random"\ncount = 2.0\nseed = 1\n', TypeMismatchError, "axes.0.count"),
        ('scene = "s.toml"\n[[axes]]\nkind = "random"\ncount = 0\nseed = 1\n', RangeError, "axes.0.count"),
        (
            'scene = "s.toml"\n[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            'a = { dist = "uniform", low = 1 }\n',
            MissingKeyError,
            "axes.0.values.a.high",
        ),
        (
            'scene = "s.toml"\n[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\na = { dist = "beta" }\n',
            ChoiceError,
            "axes.0.values.a.dist",
        ),
        (
            'scene = "s.toml"\n[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            'a = { dist = "normal", mean = 1, std = 1, low = 0 }\n',
            UnknownKeyError,
            "axes.0.values.a.low",
        ),
    ],
)
def test_sweep_faults_raise_their_class(tmp_path, text, cls, key):
    import tomllib

    from lenssim.batch import sweep

    (tmp_path / "s.toml").write_text("")
    with pytest.raises(ConfigError) as err:
        sweep.from_dict(tomllib.loads(text), source="sw.toml", base_dir=tmp_path)
    assert type(err.value) is cls and err.value.key == key and err.value.source == "sw.toml"


def test_calib_unknown_keys_are_unknown_key_errors(tmp_path):
    from lenssim.calib.dataset import read_calib_file, rig_cameras
    from lenssim.calib.targets import target_from_dict

    path = tmp_path / "c.toml"
    path.write_text("[camera]\nresolution = [8, 8]\n[calib]\nveiws = 3\n")
    with pytest.raises(UnknownKeyError) as err:
        read_calib_file(path)
    assert err.value.key == "calib.veiws" and "did you mean 'views'" in str(err.value)
    with pytest.raises(UnknownKeyError) as err:
        target_from_dict({"colls": 5})
    assert err.value.key == "calib.target.colls" and "'cols'" in str(err.value)
    with pytest.raises(UnknownKeyError) as err:
        rig_cameras([{"positon_m": [0, 0, 0]}], {}, "c.toml", tmp_path)
    assert err.value.key == "calib.rig[0].positon_m" and "'position_m'" in str(err.value)
