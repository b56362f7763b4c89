"""Sweep files: axes expansion, frame names, seeds, and bad input (one line, exit 2)."""

import json

import pytest
from batch_helpers import SWEEP, write_sweep

from lenssim.base.errors import ConfigError, KeyPathError, UnknownKeyError
from lenssim.batch import engine, sweep
from lenssim.cli import main


def test_grid_zip_product_and_names(sweep_file):
    sw = sweep.load(sweep_file)
    assert len(sw.frames) == 3 * 2 * 2
    assert [f.name for f in sw.frames[:3]] == ["f_00", "f_01", "f_02"]
    # first block varies slowest; within a grid the last key fastest
    assert sw.frames[0].params == {
        "camera.position": [0.05, 0.12, -0.75],
        "camera.fx_px": 70.0,
        "lights.1.intensity": 0.1,
    }
    assert sw.frames[1].params["lights.1.intensity"] == 0.3
    assert sw.frames[2].params["camera.fx_px"] == 90.0
    assert sw.frames[4].params["camera.position"] == [-0.1, 0.0, -0.7]
    assert sw.fixed == {"render.spp": 2}


def test_per_frame_seeds_and_geometry_groups(sweep_file, tmp_path):
    p = engine.plan(sweep.load(sweep_file))
    assert [f.params["render.seed"] for f in p.frames] == [3 + i for i in range(12)]
    # the point light's intensity is set in place (lenssim.rendering.scene_values): one loaded scene
    assert len(p.groups) == 1
    # an object's placement is not: one loaded scene per position
    moved = SWEEP.replace('"lights.1.intensity" = [0.1, 0.3]', '"objects.1.position" = [[0, 0, 0.2], [0, 0, 0.3]]')
    p2 = engine.plan(sweep.load(write_sweep(tmp_path / "moved", moved)))
    assert len(p2.groups) == 2 and all(len(g) == 6 for g in p2.groups.values())


def test_random_axis_is_seeded_and_in_range(tmp_path):
    text = """
    scene = "scene.toml"
    name = "r{index}_{camera.fx_px:.0f}"
    [[axes]]
    kind = "random"
    count = 30
    seed = 11
    [axes.values]
    "camera.position" = { dist = "uniform", low = [-0.1, 0.0, -0.9], high = [0.1, 0.1, -0.7] }
    "camera.fx_px" = { dist = "normal", mean = 80.0, std = 2.0 }
    "render.spp" = { dist = "choice", values = [1, 4] }
    """
    a = sweep.load(write_sweep(tmp_path / "a", text))
    b = sweep.load(write_sweep(tmp_path / "b", text))
    assert [f.params for f in a.frames] == [f.params for f in b.frames]
    pos = [f.params["camera.position"] for f in a.frames]
    assert all(-0.1 <= x <= 0.1 and 0 <= y <= 0.1 and -0.9 <= z <= -0.7 for x, y, z in pos)
    assert {f.params["render.spp"] for f in a.frames} == {1, 4}
    assert a.frames[0].name == f"r0_{a.frames[0].params['camera.fx_px']:.0f}"
    c = sweep.load(write_sweep(tmp_path / "c", text.replace("seed = 11", "seed = 12")))
    assert [f.params for f in c.frames] != [f.params for f in a.frames]


@pytest.mark.parametrize(
    "template",
    [
        "../x_{index}",
        "/tmp/x_{index}",
        "a/b_{index}",
        "..",
        "{index}/..",
        "x\\y{index}",
        ".hidden{index}",
        "",
        "manifest",
    ],
)
def test_names_cannot_leave_the_output_folder(tmp_path, template):
    path = write_sweep(tmp_path, f'scene = "scene.toml"\nname = {json.dumps(template)}\n')
    with pytest.raises(ConfigError) as err:
        sweep.load(path)
    assert err.value.key == "name"


def test_name_from_a_value_with_a_slash_is_refused(tmp_path):
    text = """
    scene = "scene.toml"
    name = "{objects.0.material.type}"
    [[axes]]
    kind = "zip"
    [axes.values]
    "objects.0.material.type" = ["../../etc", "diffuse"]
    """
    with pytest.raises(ConfigError, match="frame 0.*plain file name"):
        sweep.load(write_sweep(tmp_path, text))


@pytest.mark.parametrize(
    "text, key",
    [
        (
            'scene = "scene.toml"\nname = "same"\n[[axes]]\nkind = "zip"\n[axes.values]\n"render.seed" = [1, 2]\n',
            "name",
        ),
        ('scene = "nope.toml"\n', "scene"),
        ('scene = "scene.toml"\nbogus = 1\n', "bogus"),
        ('scene = "scene.toml"\n[[axes]]\nkind = "spiral"\n', "axes.0.kind"),
        (
            'scene = "scene.toml"\n[[axes]]\nkind = "zip"\n[axes.values]\n"camera.fx_px" = [1.0]\n'
            '"camera.fy_px" = [1.0, 2.0]\n',
            "axes.0.values.camera.fy_px",
        ),
        (
            'scene = "scene.toml"\n[[axes]]\nkind = "random"\ncount = 3\n[axes.values]\n'
            '"camera.fx_px" = { dist = "uniform", low = 1 }\n',
            "axes.0.seed",
        ),
        ('scene = "scene.toml"\nname = "{nope}"\n', "name"),
    ],
)
def test_bad_sweep_files(tmp_path, text, key):
    with pytest.raises(ConfigError) as err:
        sweep.load(write_sweep(tmp_path, text))
    assert err.value.key == key


def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    path = write_sweep(
        tmp_path, 'scene = "scene.toml"\n[[axes]]\nkind = "grid"\n[axes.values]\n"camera.fxx_px" = [1.0, 2.0]\n'
    )
    assert main(["batch", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "camera.fxx_px" in err and "fx_px" in err
    assert not (tmp_path / "out").exists()
    bad_toml = write_sweep(tmp_path / "t", 'scene = "scene.toml"\nname = \n')
    assert main(["batch", str(bad_toml)]) == 2


@pytest.mark.parametrize(
    "key, value, cls",
    [
        ("camra.fx_px", "1.0", UnknownKeyError),
        ("camera.fxx_px", "1.0", UnknownKeyError),
        ("objects.7.position", "[0.0, 0.0, 0.0]", KeyPathError),
        ("render.spp.x", "1", KeyPathError),
        ("lens.distortion.kk1", "0.1", UnknownKeyError),
        ("sensor.read_nois_e", "1.0", UnknownKeyError),
    ],
)
def test_a_key_that_does_not_exist_is_a_sweep_error(tmp_path, key, value, cls):
    path = write_sweep(tmp_path, f'scene = "scene.toml"\n[[axes]]\nkind = "zip"\n[axes.values]\n"{key}" = [{value}]\n')
    with pytest.raises(ConfigError) as err:
        engine.plan(sweep.load(path))
    assert err.value.key == f"axes: {key}" and err.value.source == str(path)
    assert type(err.value) is cls  # told apart by class, not by the words of the message


@pytest.mark.parametrize(
    "key, value", [("camera.fx_px", "-1.0"), ("lens.distortion.k1", "nan"), ("render.sampler", '"sobol"')]
)
def test_a_bad_value_is_the_frames_error(tmp_path, key, value):
    """A key that exists with a value out of its range makes that frame invalid; the sweep plans."""
    path = write_sweep(tmp_path, f'scene = "scene.toml"\n[[axes]]\nkind = "zip"\n[axes.values]\n"{key}" = [{value}]\n')
    frames = engine.plan(sweep.load(path)).frames
    assert len(frames) == 1 and frames[0].geometry is None and key in frames[0].error


def test_dry_run_lists_frames(sweep_file, capsys, tmp_path):
    assert main(["batch", str(sweep_file), "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 13 and out[0].split()[:2] == ["0", "f_00"]
    assert "12 frames, 1 geometry group(s)" in out[-1]


def test_typed_values_apply_as_set_does():
    """A sweep frame's typed values reach the scene as `render --set` text would, with no text between."""
    import copy

    from lenssim import scene as scene_mod

    raw = {"camera": {"resolution": [8, 8]}, "objects": [{"type": "sphere", "material": {"type": "diffuse"}}]}
    for key, v, literal in (
        ("camera.f_number", 0.1, "0.1"),
        ("camera.fx_px", 123.45678901234567, "123.45678901234567"),
        ("camera.skew_px", -2.5e-17, "-2.5e-17"),
        ("render.spp", 3, "3"),
        ("render.depth_map", True, "true"),
        ("name", "a_q-b", '"a_q-b"'),
        ("camera.position", [0.1, 2, 3], "[0.1, 2, 3]"),
        ("objects.0.material", {"type": "diffuse", "reflectance": 0.5}, '{type = "diffuse", reflectance = 0.5}'),
    ):
        typed = scene_mod.apply_values(copy.deepcopy(raw), {key: v})
        text = scene_mod.apply_overrides(copy.deepcopy(raw), [f"{key}={literal}"])
        assert typed == text, key
