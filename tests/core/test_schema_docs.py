"""The key tables people read agree with the schema the loader checks: scenes/README.md's tables
are the output of ``lenssim schema --markdown``, and README.md's examples, lens table, sensor,
material and light key lists name keys (and defaults) the schema has."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import jsonschema
import pytest

from lenssim.cli import main

REPO = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- keys:begin -->", "<!-- keys:end -->"


def _generated_block(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    assert text.count(BEGIN) == 1 and text.count(END) == 1, f"{path}: one {BEGIN} ... {END} block"
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip() + "\n"


def test_scenes_readme_tables_are_the_generated_ones():
    """Regenerate with: python -m lenssim.scene.tree --write (or paste `lenssim schema --markdown`)."""
    from lenssim.scene.tree import markdown

    assert _generated_block(REPO / "scenes" / "README.md") == markdown()


def test_markdown_flag_prints_the_tables(capsys):
    from lenssim.scene.tree import markdown

    assert main(["schema", "--markdown"]) == 0
    assert capsys.readouterr().out == markdown()
    assert main(["schema", "--markdown", "--sweep"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_tables_list_every_key_with_its_default_and_unit():
    """The generator's negative control: a row for each key of each table, default and unit in it."""
    from lenssim.lens.config import AXIAL_FIELDS
    from lenssim.scene.keys import CAMERA_FIELDS, RENDER_FIELDS
    from lenssim.scene.tree import markdown
    from lenssim.sensor.config import PTC_FIELDS, SENSOR_FIELDS

    text = markdown()

    def rows(title):
        section = text.split(f"#### {title}\n", 1)[1].split("\n#### ", 1)[0]
        return {m.group(1): m.group(0) for m in re.finditer(r"^\| `([^`]+)` \|.*$", section, re.M)}

    for title, fields in (
        ("`[render]`", RENDER_FIELDS),
        ("`[camera]`", CAMERA_FIELDS),
        ("`[sensor]`", SENSOR_FIELDS),
        ("`[sensor.ptc]`", PTC_FIELDS),
        ('`[lens.chromatic]` with model = "axial"', AXIAL_FIELDS),
    ):
        got = rows(title)
        assert list(got) == list(fields), title
        for key, field in fields.items():
            cells = [c.strip() for c in got[key].strip("|").split(" | ")]
            assert cells[2] == field.unit, (title, key)
    assert "`[610, 550, 465]`" in rows('`[lens.chromatic]` with model = "axial"')["wavelengths_nm"]
    assert "| 1..1048576 |" in rows("`[render]`")["spp"]
    assert "`required`" in rows("`[camera]`")["resolution"]


def _toml_blocks(path: Path):
    text = path.read_text(encoding="utf-8")
    for m in re.finditer(r"^( *)```toml\n(.*?)^\1```", text, re.S | re.M):
        indent = len(m.group(1))
        yield tomllib.loads("\n".join(line[indent:] for line in m.group(2).splitlines()))


#: The documentation: the front page and the site's pages.
DOCS = ["README.md", *sorted(f"docs/{p.name}" for p in (REPO / "docs").glob("*.md"))]


def docs_text() -> str:
    return "\n\n".join((REPO / doc).read_text(encoding="utf-8") for doc in DOCS)


@pytest.mark.parametrize(
    "doc,schema_args", [*((doc, ["schema"]) for doc in DOCS), ("sweeps/README.md", ["schema", "--sweep"])]
)
def test_readme_examples_pass_the_schema(capsys, doc, schema_args):
    """Every TOML example of the documentation (scene fragments) and of sweeps/README.md (sweep files)."""
    import json

    assert main(schema_args) == 0
    schema = json.loads(capsys.readouterr().out)
    schema.pop("required")  # fragments: a [lens] example has no [camera]
    validator = jsonschema.Draft202012Validator(schema)
    blocks = list(_toml_blocks(REPO / doc))
    assert blocks or doc not in ("docs/scene-files.md", "sweeps/README.md")
    for block in blocks:
        assert not [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(block)]


def _expand(text: str) -> list[str]:
    """`k1`…`k6`, `p1` → k1, k2, ..., k6, p1."""
    names = []
    for m in re.finditer(r"`([a-zA-Z_]+?)(\d*)`(?:…`\1(\d+)`)?", text):
        stem, first, last = m.group(1), m.group(2), m.group(3)
        if last:
            names += [f"{stem}{i}" for i in range(int(first), int(last) + 1)]
        else:
            names.append(f"{stem}{first}")
    return names


def test_readme_lens_table_names_the_schema_keys_and_defaults():
    from lenssim.lens.config import AXIAL_FIELDS, DISTORTION_FIELDS, TCA_FIELDS

    text = docs_text()
    rows = {m.group(1).strip(): m.group(2) for m in re.finditer(r"^\| ([a-z_0-9 /]+) \| (.*?) \|", text, re.M)}
    same = lambda names, fields: sorted(names) == sorted(fields)  # noqa: E731
    assert same(_expand(rows["opencv"]), DISTORTION_FIELDS["opencv"])
    assert same(_expand(rows["fisheye"]), DISTORTION_FIELDS["fisheye"])
    assert "(default 180)" in rows["fisheye"] and DISTORTION_FIELDS["fisheye"]["field_deg"].default == 180.0
    poly3, ptlens = rows["poly3 / ptlens"].split(" / ")
    assert same(_expand(poly3), DISTORTION_FIELDS["poly3"]) and same(_expand(ptlens), DISTORTION_FIELDS["ptlens"])
    assert same(_expand(rows["tca_poly3"]), TCA_FIELDS)
    assert same(_expand(rows["axial"]), AXIAL_FIELDS)
    assert "([610, 550, 465])" in rows["axial"] and AXIAL_FIELDS["wavelengths_nm"].default == [610.0, 550.0, 465.0]
    assert '("G")' in rows["axial"] and AXIAL_FIELDS["focus_channel"].default == "G"


def _paragraph(text: str, start: str) -> str:
    return text.split(start, 1)[1].split("\n\n", 1)[0]


def test_readme_sensor_keys_are_the_schema_keys():
    from lenssim.sensor.config import SENSOR_FIELDS

    text = _paragraph(docs_text(), "Keys (file units").split("Shipped sensors")[0]
    named = {m.group(1) for m in re.finditer(r"`\[?([a-z_]+)\]?(?: = [^`]*)?`", text)}
    assert named <= set(SENSOR_FIELDS)
    assert set(SENSOR_FIELDS) - named <= {"name", "description", "reference", "preset", "file"}  # told above


def test_readme_material_and_light_keys_are_schema_keys():
    from lenssim.scene.keys import LIGHT_FIELDS, MATERIAL_FIELDS, TEXTURE_FIELDS

    text = _paragraph(docs_text(), "Material keys:")
    materials, lights = text.split("Lights:", 1)
    for table, part in ((MATERIAL_FIELDS, materials.split(";")[0]), (LIGHT_FIELDS, lights)):
        for m in re.finditer(r"((?:`[a-z]+`/?)+) \(([^)]*)\)", part):
            kinds = re.findall(r"`([a-z]+)`", m.group(1))
            keys = [w for w in re.findall(r"\b[a-z_0-9]+\b", re.sub(r'"[^"]*"|e\.g\.', "", m.group(2)))]
            assert kinds and all(k in table for k in kinds), kinds
            assert set(keys) <= set().union(*(table[k] for k in kinds)), (kinds, keys)
    for kind in ("checkerboard", "bitmap"):
        braces = re.search(r'\{ type = "' + kind + r'",?([^}]*)\}', text).group(1)
        keys = re.findall(r"\b([a-z_0-9]+)\b(?: = \[[^]]*\])?", re.sub(r"\[[^]]*\]", "", braces))
        assert keys and set(keys) <= set(TEXTURE_FIELDS[kind]), (kind, keys)
