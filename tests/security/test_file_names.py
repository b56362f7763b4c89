"""Names that become file names: one rule (lenssim.base.names), refused before anything renders or is written."""

import json
import os
import textwrap

import pytest

from lenssim.base.errors import ConfigError
from lenssim.base.names import MAX_STEM_LEN, check_file_stem
from lenssim.cli import main

SCENE = textwrap.dedent("""
    {name_line}
    [render]
    spp = 1
    [camera]
    resolution = [8, 6]
    focal_length_mm = 35.0
    sensor_width_mm = 36.0
    position = [0, 0, -2]
    look_at = [0, 0, 0]
    [[lights]]
    type = "constant"
""")

BAD_NAMES = [
    "../../x",
    "/tmp/lenssim-abs-x",
    "sub/dir",
    "..",
    ".",
    ".hidden",
    "a\nb",
    "a\x00b",
    "a\\b",
    "",
    "my scene",
    "x" * (MAX_STEM_LEN + 1),
    "caf\u00e9",
    "\u0430bc",
    "a*b",
    "a:b",
    "a\tb",
    "a$HOME",
]
GOOD_NAMES = ["a", "frame_0001", "edge_0.7m", "f-2.8", "-0.05", "A.b-c_D", "x" * MAX_STEM_LEN, "a..b"]


def files_under(root):
    return sorted(os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs)


@pytest.mark.parametrize("value", BAD_NAMES)
def test_rule_refuses(value):
    with pytest.raises(ConfigError) as err:
        check_file_stem(value, "bad.toml", "name")
    text = str(err.value)
    assert text.startswith("bad.toml: name: must be a plain file name: ") and "\n" not in text
    assert repr(value)[:20] in text


@pytest.mark.parametrize("value", GOOD_NAMES)
def test_rule_accepts(value):
    assert check_file_stem(value, "ok.toml", "name") == value


@pytest.mark.parametrize("value", [None, 3, b"abc", ["a"]])
def test_rule_refuses_non_strings(value):
    with pytest.raises(ConfigError):
        check_file_stem(value, "bad.toml", "name")


def render_refused(tmp_path, capsys, scene_text, scene_file="bad.toml", args=()):
    """Run `lenssim render` in a fresh folder; assert exit 2, one line, and that no file appeared anywhere."""
    work = tmp_path / "work" / "deep"
    work.mkdir(parents=True)
    scene = work / scene_file
    scene.write_text(scene_text)
    before = files_under(tmp_path)
    rc = main(["render", str(scene), "-o", str(work / "out"), *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert files_under(tmp_path) == before, "a file was written"
    assert not (work / "out").exists()
    return lines[0]


@pytest.mark.parametrize("value", BAD_NAMES[:12])
def test_render_refuses_a_bad_scene_name_before_writing(tmp_path, capsys, value):
    line = render_refused(tmp_path, capsys, SCENE.format(name_line=f"name = {json.dumps(value)}"))
    assert "bad.toml: name: must be a plain file name" in line
    assert not (tmp_path / "x.exr").exists() and not (tmp_path / "x.json").exists()


def test_render_refuses_a_name_set_on_the_command_line(tmp_path, capsys):
    line = render_refused(tmp_path, capsys, SCENE.format(name_line=""), args=["--set", 'name="../../x"'])
    assert "name: must be a plain file name" in line and "'../../x'" in line


def test_render_refuses_a_default_name_from_a_bad_file_stem(tmp_path, capsys):
    line = render_refused(tmp_path, capsys, SCENE.format(name_line=""), scene_file="my scene.toml")
    assert "my scene.toml: name: the default name (the file's stem) must be a plain file name" in line
    assert "'my scene'" in line and "set name" in line


def test_render_default_folder_is_named_by_the_checked_name(tmp_path, capsys, monkeypatch):
    """Without -o the folder is renders/<name>: a good name lands there and nowhere else."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "good.toml").write_text(SCENE.format(name_line='name = "ok_1"'))
    assert main(["render", "good.toml", "--quiet"]) == 0, capsys.readouterr().err
    assert files_under(tmp_path) == [
        "good.toml",
        "renders/ok_1/ok_1.exr",
        "renders/ok_1/ok_1.json",
        "renders/ok_1/ok_1.png",
    ]


def test_output_writer_checks_its_base_name_again(tmp_path):
    from lenssim.frame.pipeline import write_outputs

    with pytest.raises(ConfigError, match="output name: must be a plain file name"):
        write_outputs(object(), tmp_path / "out", "../escape")
    assert files_under(tmp_path) == []


@pytest.mark.parametrize("value", ["../x_{index}", "a\\nb{index}", "caf\u00e9_{index}", "x_{index} y"])
def test_batch_refuses_bad_frame_names_before_writing(tmp_path, capsys, value):
    (tmp_path / "scene.toml").write_text(SCENE.format(name_line=""))
    (tmp_path / "s.toml").write_text(f'scene = "scene.toml"\nname = "{value}"\n')
    before = files_under(tmp_path)
    assert main(["batch", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "s.toml: name: frame 0: must be a plain file name" in err
    assert files_under(tmp_path) == before


def test_batch_refuses_a_default_folder_from_a_bad_sweep_stem(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scene.toml").write_text(SCENE.format(name_line=""))
    (tmp_path / "my sweep.toml").write_text('scene = "scene.toml"\n')
    assert main(["batch", "my sweep.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "my sweep.toml: the file's stem names the default output folder" in err
    assert "pass -o DIR" in err and not (tmp_path / "renders").exists()


def test_calib_refuses_a_bad_rig_camera_name_before_writing(tmp_path, capsys):
    text = SCENE.format(name_line="") + textwrap.dedent("""
        [calib]
        views = 1
        [calib.target]
        type = "checkerboard"
        cols = 4
        rows = 3
        square_mm = 30.0
        [[calib.rig]]
        name = "../right"
        position_m = [0.12, 0.0, 0.0]
    """)
    (tmp_path / "rig.toml").write_text(text)
    before = files_under(tmp_path)
    assert main(["calib", "make", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "rig.toml: calib.rig[0].name: must be a plain file name" in err
    assert files_under(tmp_path) == before
