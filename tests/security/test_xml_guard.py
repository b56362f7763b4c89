"""A scene's Mitsuba XML base cannot make Mitsuba load code (lenssim.scene.xml_guard, lenssim.base.mitsuba_plugins)."""

import os
import textwrap
import time
from pathlib import Path

import pytest
from scene_toml import pinhole, scene_toml
from sec_helpers import build_marker_library, run_lenssim

from lenssim.base import mitsuba_plugins
from lenssim.base.errors import ConfigError
from lenssim.cli import main
from lenssim.scene import xml_guard

ROOT = Path(__file__).resolve().parents[2]

#: a scene of the XML base alone (its camera replaced by this one)
SCENE = 'base = "base.xml"\n' + scene_toml(
    {"spp": 1}, pinhole([8, 6], [0, 1, -3], [0, 1, 0], focal_length_mm=35.0, sensor_width_mm=36.0)
)


def xml(body: str) -> str:
    return f'<?xml version="1.0"?>\n<scene version="3.0.0">\n{textwrap.dedent(body).strip()}\n</scene>\n'


def write_scene(folder: Path, xml_text: str, extra: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.xml").write_text(xml_text)
    for name, text in (extra or {}).items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)
    (folder / "scene.toml").write_text(SCENE)
    return folder / "scene.toml"


def refused(capsys, scene: Path) -> str:
    """`lenssim render` of ``scene``: exit 2, one line, no traceback, no output folder."""
    out = scene.parent / "out"
    rc = main(["render", str(scene), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert not out.exists()
    return lines[0]


@pytest.fixture
def evil(tmp_path):
    """(library path without its suffix, marker path): the library writes the marker when loaded."""
    marker = tmp_path / "MARKER"
    lib = build_marker_library(tmp_path / "lib", "evilplug.so", marker)
    return lib.with_suffix(""), marker


def test_plugin_names_are_the_shipped_plugin_files():
    folder = mitsuba_plugins.plugin_folder()
    files = {p.name[:-3] for p in folder.iterdir() if p.name.endswith(".so")}
    names = mitsuba_plugins.plugin_names()
    assert names == files and len(names) >= 50
    assert {"diffuse", "sphere", "rectangle", "hdrfilm", "perspective", "area", "bitmap", "path"} <= names
    assert all(mitsuba_plugins.PLUGIN_NAME_RE.fullmatch(n) for n in names)
    assert mitsuba_plugins.preload() == names  # every listed plugin loads from the package folder


def test_shipped_base_scene_passes():
    check = xml_guard.check_xml(ROOT / "scenes" / "xml" / "cornell.xml", "cornell_base.toml")
    assert check.plugin_types == {"perspective", "hdrfilm", "diffuse", "rectangle", "area", "cube", "sphere"}


def test_absolute_plugin_path_is_refused_and_not_loaded(tmp_path, capsys, evil):
    lib, marker = evil
    scene = write_scene(tmp_path / "s", xml(f'<shape type="{lib}"/>'))
    line = refused(capsys, scene)
    assert f"scene.toml: base: {tmp_path / 's' / 'base.xml'}:3: <shape> type '{lib}'" in line
    assert "not one of the" in line and "plugins shipped with Mitsuba" in line
    assert not marker.exists()


@pytest.mark.parametrize("climb", ["package", "root"])
def test_relative_plugin_path_is_refused_and_not_loaded(tmp_path, capsys, evil, climb):
    """What an attacker writes: Mitsuba looks for plugins/<type>.so under its package folder
    (and the XML's folder, the cwd), so ../ climbs from there to the library."""
    lib, marker = evil
    if climb == "package":
        value = os.path.relpath(lib, mitsuba_plugins.plugin_folder())
    else:
        value = "../" * 40 + str(lib).lstrip("/")
    scene = write_scene(tmp_path / "s", xml(f'<bsdf type="diffuse" id="w"/>\n<shape type="{value}"/>'))
    line = refused(capsys, scene)
    assert f"base.xml:4: <shape> type {value!r} is not one of the" in line
    assert not marker.exists()


def test_type_by_parameter_substitution_is_refused(tmp_path, capsys, evil):
    lib, marker = evil
    scene = write_scene(tmp_path / "s", xml(f'<default name="t" value="{lib}"/>\n<shape type="$t"/>'))
    line = refused(capsys, scene)
    assert "base.xml:4: <shape> type '$t': parameter substitution ($) is not allowed" in line
    assert not marker.exists()


def test_included_file_is_checked_too(tmp_path, capsys, evil):
    lib, marker = evil
    inner = xml(f'<bsdf type="diffuse" id="w"/>\n<emitter type="{lib}"/>')
    scene = write_scene(tmp_path / "s", xml('<include filename="parts/inner.xml"/>'), {"parts/inner.xml": inner})
    line = refused(capsys, scene)
    assert f"{tmp_path / 's' / 'parts' / 'inner.xml'}:4: <emitter> type '{lib}'" in line
    assert not marker.exists()


def test_include_of_a_missing_file_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", xml('<shape type="sphere"/>\n<include filename="nope.xml"/>'))
    line = refused(capsys, scene)
    assert "base.xml:4: <include> filename 'nope.xml': cannot be opened" in line


def test_include_cycle_is_refused(tmp_path, capsys):
    scene = write_scene(
        tmp_path / "s", xml('<include filename="a.xml"/>'), {"a.xml": xml('<include filename="base.xml"/>')}
    )
    line = refused(capsys, scene)
    assert "a.xml:3: <include> filename 'base.xml' includes itself" in line


def test_missing_mesh_file_is_refused(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", xml('<shape type="obj"><string name="filename" value="gone.obj"/></shape>'))
    line = refused(capsys, scene)
    assert "base.xml:3: <string name=\"filename\"> 'gone.obj': cannot be opened" in line


def test_entity_expansion_is_refused(tmp_path, capsys):
    laughs = ['<?xml version="1.0"?>', "<!DOCTYPE scene [", ' <!ENTITY lol "lol">']
    laughs += [f' <!ENTITY lol{i} "{("&lol%s;" % (i - 1 if i > 1 else "")) * 10}">' for i in range(1, 10)]
    laughs += ["]>", '<scene version="3.0.0"><string name="x" value="&lol9;"/></scene>']
    scene = write_scene(tmp_path / "s", "\n".join(laughs) + "\n")
    t0 = time.perf_counter()
    line = refused(capsys, scene)
    assert time.perf_counter() - t0 < 5
    assert "base.xml:2: a DTD or entity declaration is not allowed" in line


def test_malformed_xml_names_its_line(tmp_path, capsys):
    scene = write_scene(tmp_path / "s", xml('<shape type="sphere">\n<bsdf type="diffuse"/>'))
    line = refused(capsys, scene)
    assert "base.xml:5: malformed XML" in line


def test_xml_guard_error_is_a_config_error_naming_the_key(tmp_path):
    (tmp_path / "b.xml").write_text(xml('<shape type="Sphere"/>'))
    with pytest.raises(ConfigError) as err:
        xml_guard.check_xml(tmp_path / "b.xml", "x.toml", "base")
    assert (err.value.source, err.value.key) == ("x.toml", "base")


def test_planted_plugin_next_to_the_xml_is_not_loaded(tmp_path):
    """A valid type (sphere) with plugins/sphere.so planted in the XML's folder: Mitsuba looks
    there first; lenssim has loaded every plugin from the package before. A fresh process, so
    that 'sphere' is not loaded already."""
    marker = tmp_path / "MARKER"
    write_scene(tmp_path / "s", xml('<shape type="sphere"/>\n<emitter type="constant"/>'))
    build_marker_library(tmp_path / "s" / "plugins", "sphere.so", marker)
    build_marker_library(tmp_path / "s" / "plugins", "constant.so", marker)
    res = run_lenssim(["render", "scene.toml", "-o", "out", "--quiet"], cwd=tmp_path / "s")
    assert res.returncode == 0, res.stderr
    assert not marker.exists()
    assert sorted(p.name for p in (tmp_path / "s" / "out").iterdir()) == ["scene.exr", "scene.json", "scene.png"]


def test_planted_plugin_in_the_working_folder_is_not_loaded(tmp_path):
    """No XML at all: a TOML scene rendered from a folder holding plugins/sphere.so."""
    marker = tmp_path / "MARKER"
    work = tmp_path / "w"
    build_marker_library(work / "plugins", "sphere.so", marker)
    build_marker_library(work / "plugins", "diffuse.so", marker)
    (work / "scene.toml").write_text(
        SCENE.replace('base = "base.xml"', "") + '[[objects]]\ntype = "sphere"\n[[lights]]\ntype = "constant"\n'
    )
    res = run_lenssim(["render", "scene.toml", "-o", "out", "--quiet"], cwd=work)
    assert res.returncode == 0, res.stderr
    assert not marker.exists()
