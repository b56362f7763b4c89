"""Red-team corpus, the other input files: sweep files (``lenssim batch``), Mitsuba XML ``base``
scenes (entities, includes, plugin types, substitutions, files they name) and the ``[calib]``
table of a calibration file. Each must be refused: exit 2, one stderr line naming the file and
the key (the XML file and line for a base scene), nothing written."""

from __future__ import annotations

from rt_helpers import CALIB_TOML, Case, check_case, params, png_bytes, scene, steps, write

BATCH = ["batch", "{P}/sweep.toml", "-o", "{O}", "--progress", "none"]
SW = "{P}/sweep.toml"
GRID = '[[axes]]\nkind = "grid"\n[axes.values]\n"render.seed" = [0, 1]\n'


def sweep(id, names, text, *more, **kw):
    names = (names,) if isinstance(names, str) else tuple(names)
    return Case(f"sweep-{id}", BATCH, (SW, *names), steps(write("sweep.toml", text), *more), **kw)


def top(id, key, line, axes=GRID):
    return sweep(id, key, f'scene = "scene.toml"\n{line}\n{axes}')


def axis(id, key, body):
    return sweep(id, key, f'scene = "scene.toml"\n[[axes]]\n{body}\n')


def rand(id, key, values, count="count = 2\nseed = 1"):
    return axis(id, key, f'kind = "random"\n{count}\n[axes.values]\n{values}')


R = "{P}/scene.toml"
XML_HEAD = '<scene version="3.0.0">\n'


def xml(id, body, *more, names=("base",), raw=None):
    """A base-scene case: the scene names ``base = "b.xml"``; the line names the scene file and
    ``base`` (and the XML file)."""
    text = raw if raw is not None else XML_HEAD + body + "\n</scene>\n"
    return Case(
        f"xml-{id}",
        ["render", R, "-o", "{O}"],
        (R, *names),
        steps(scene(top='base = "b.xml"'), write("b.xml", text), *more),
    )


CAL = ["calib", "make", "{P}/calib.toml", "-o", "{O}", "--quiet"]
CF = "{P}/calib.toml"


def calib(id, key, extra, base=CALIB_TOML):
    """A calib-file case: ``extra`` TOML appended to (or ``base`` replacing) the valid calibration file."""
    return Case(f"calib-{id}", CAL, (CF, key), write("calib.toml", base + "\n" + extra))


def calib_table(id, key, table, body):
    text = CALIB_TOML.split("[calib]")[0] + f"[calib]\nviews = 1\n[calib.{table}]\n{body}\n"
    return Case(f"calib-{id}", CAL, (CF, key), write("calib.toml", text))


CASES = [
    # -- sweep files: the top level ---------------------------------------------------------------
    sweep("scene-int", "scene", "scene = 5\n" + GRID),
    sweep("scene-empty", "scene", 'scene = ""\n' + GRID),
    sweep("scene-folder", "scene", 'scene = "."\n' + GRID),
    sweep("scene-dev-zero", "scene", 'scene = "/dev/zero"\n' + GRID),
    sweep("scene-long-name", "scene", f'scene = "{"s" * 5000}.toml"\n' + GRID),
    Case(
        "sweep-scene-is-a-sweep",
        BATCH,
        ("{P}/s2.toml",),
        steps(write("sweep.toml", 'scene = "s2.toml"\n' + GRID), write("s2.toml", 'scene = "scene.toml"\n')),
    ),
    sweep("deep", (), 'scene = "scene.toml"\nx = ' + "[" * 3000 + "]" * 3000 + "\n"),
    top("name-absolute", "name", 'name = "/tmp/{index}"'),
    top("name-subfolder", "name", 'name = "{index}/x"'),
    top("name-empty", "name", 'name = ""'),
    top("name-nul", "name", 'name = "{index}\\u0000"'),
    top("name-attribute", "name", 'name = "{index.__class__}"'),
    top("name-item", "name", 'name = "{index[0]}"'),
    top("name-positional", "name", 'name = "{0}"'),
    top("name-too-long", "name", 'name = "{index:>200}"'),
    top("name-bad-spec", "name", 'name = "{index:%Q}"'),
    top("name-unclosed", "name", 'name = "{index"'),
    top("name-reserved-manifest", "name", 'name = "manifest"', axes=GRID.replace("[0, 1]", "[0]")),
    top("name-reserved-batch", "name", 'name = "batch"', axes=GRID.replace("[0, 1]", "[0]")),
    top("name-unicode", "name", 'name = "f\\u00e9{index}"'),
    top("seeds-int", "seeds", "seeds = 1"),
    top("set-nested-bad-value", "set.camera.fx_px", "[set.camera]\nfx_px = -1.0"),
    top("axes-int", "axes", "axes = 5", axes=""),
    # -- sweep files: axes ------------------------------------------------------------------------------
    axis("kind-missing", "axes.0.kind", '[axes.values]\n"render.seed" = [0, 1]'),
    axis("values-empty", "axes.0.values", 'kind = "grid"\n[axes.values]'),
    axis(
        "grid-too-many",
        "axes",
        'kind = "grid"\n[axes.values]\n"render.seed" = ['
        + ", ".join(map(str, range(1001)))
        + ']\n[[axes]]\nkind = "grid"\n[axes.values]\n"render.spp" = ['
        + ", ".join(map(str, range(1, 1002)))
        + "]",
    ),
    axis("zip-not-list", "axes.0.values.render.seed", 'kind = "zip"\n[axes.values]\n"render.seed" = "0,1"'),
    axis("key-object-out-of-range", "objects.5", 'kind = "grid"\n[axes.values]\n"objects.5.radius" = [1.0, 2.0]'),
    axis("key-empty", "axes", 'kind = "grid"\n[axes.values]\n"" = [1, 2]'),
    rand("count-missing", "axes.0.count", '"render.spp" = { dist = "choice", values = [1, 2] }', count="seed = 1"),
    rand(
        "count-huge",
        "axes.0.count",
        '"render.spp" = { dist = "choice", values = [1, 2] }',
        count=f"count = {10**12}\nseed = 1",
    ),
    rand(
        "count-string",
        "axes.0.count",
        '"render.spp" = { dist = "choice", values = [1, 2] }',
        count='count = "3"\nseed = 1',
    ),
    rand(
        "count-bool",
        "axes.0.count",
        '"render.spp" = { dist = "choice", values = [1, 2] }',
        count="count = true\nseed = 1",
    ),
    rand("seed-missing", "axes.0.seed", '"render.spp" = { dist = "choice", values = [1, 2] }', count="count = 2"),
    rand("value-not-table", "axes.0.values.render.spp", '"render.spp" = [1, 2]'),
    rand("dist-missing", "axes.0.values.render.spp.dist", '"render.spp" = { low = 1, high = 2 }'),
    rand("uniform-no-high", "axes.0.values.camera.fx_px.high", '"camera.fx_px" = { dist = "uniform", low = 1.0 }'),
    rand("uniform-nan", "axes.0.values.camera.fx_px", '"camera.fx_px" = { dist = "uniform", low = nan, high = 10.0 }'),
    rand("uniform-inf", "axes.0.values.camera.fx_px", '"camera.fx_px" = { dist = "uniform", low = 1.0, high = inf }'),
    rand(
        "uniform-strings", "axes.0.values.camera.fx_px", '"camera.fx_px" = { dist = "uniform", low = "a", high = "b" }'
    ),
    rand(
        "uniform-2d",
        "axes.0.values.camera.position",
        '"camera.position" = { dist = "uniform", low = [[0.0, 0.0]], high = [[1.0, 1.0]] }',
    ),
    rand(
        "uniform-shapes",
        "axes.0.values.camera.position",
        '"camera.position" = { dist = "uniform", low = [0.0, 0.0, -2.0], high = [1.0, 1.0] }',
    ),
    rand(
        "uniform-extra-key",
        "axes.0.values.camera.fx_px.mean",
        '"camera.fx_px" = { dist = "uniform", low = 1.0, high = 2.0, mean = 1.5 }',
    ),
    rand("choice-not-list", "axes.0.values.render.spp.values", '"render.spp" = { dist = "choice", values = 4 }'),
    # -- Mitsuba XML base scenes --------------------------------------------------------------------
    xml(
        "external-entity",
        "",
        raw='<?xml version="1.0"?>\n<!DOCTYPE s [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
        '<scene version="3.0.0"><shape type="sphere"><string name="id" value="&x;"/></shape></scene>\n',
    ),
    xml(
        "doctype-only",
        "",
        raw='<?xml version="1.0"?>\n<!DOCTYPE scene SYSTEM "http://127.0.0.1:9/x.dtd">\n'
        '<scene version="3.0.0"><shape type="sphere"/></scene>\n',
    ),
    xml("include-dev-zero", '<include filename="/dev/zero"/>'),
    xml("include-itself", '<include filename="b.xml"/>'),
    xml("include-folder", '<include filename="."/>'),
    xml("include-no-filename", "<include/>"),
    xml("include-substitution", '<include filename="$file"/>'),
    xml(
        "include-chain-too-deep",
        '<include filename="i0.xml"/>',
        *[write(f"i{k}.xml", XML_HEAD + f'<include filename="i{k + 1}.xml"/>\n</scene>\n') for k in range(20)],
        write("i20.xml", XML_HEAD + "</scene>\n"),
    ),
    xml(
        "include-bad-plugin",
        '<include filename="i.xml"/>',
        write("i.xml", XML_HEAD + '<shape type="evil"/>\n</scene>\n'),
    ),
    xml("plugin-unknown", '<shape type="evilplugin"/>'),
    xml("plugin-path", '<shape type="../../tmp/evil"/>'),
    xml("plugin-absolute", '<bsdf type="/tmp/libevil"/>'),
    xml("plugin-empty", '<shape type=""/>'),
    xml("filename-substitution", '<shape type="obj"><string name="filename" value="$f"/></shape>'),
    xml("filename-dev-zero", '<shape type="obj"><string name="filename" value="/dev/zero"/></shape>'),
    xml("filename-folder", '<shape type="ply"><string name="filename" value="."/></shape>'),
    xml(
        "spectrum-file-missing",
        '<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" filename="gone.spd"/></bsdf></shape>',
    ),
    xml("path-missing", '<path value="/nonexistent/folder"/>'),
    xml("binary", "", raw="\x00\x01\x02garbage"),
    xml("empty", "", raw=""),
    xml("not-a-scene", "", raw="<html><body>hello</body></html>\n"),
    xml(
        "mesh-garbage",
        '<shape type="obj"><string name="filename" value="g.obj"/></shape>',
        write("g.obj", "this is not a mesh\n" * 3),
    ),
    xml(
        "texture-not-image",
        '<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">'
        '<string name="filename" value="t.png"/></texture></bsdf></shape>',
        write("t.png", "not an image\n"),
    ),
    xml(
        "texture-huge-header",
        '<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance">'
        '<string name="filename" value="big.png"/></texture></bsdf></shape>',
        write("big.png", png_bytes(100000, 100000, b"x\x9c\x03\x00")),
    ),
    xml(
        "envmap-rgbe-huge",
        '<emitter type="envmap"><string name="filename" value="h.hdr"/></emitter>',
        write("h.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + b"\x02\x02\x00\x10" * 4),
    ),
    Case(
        "xml-base-folder",
        ["render", R, "-o", "{O}"],
        (R, "base"),
        steps(scene(top='base = "d.xml"'), lambda p, r: (p / "d.xml").mkdir()),
    ),
    Case(
        "xml-base-dev-zero",
        ["render", R, "-o", "{O}"],
        (R, "base"),
        steps(scene(top='base = "z.xml"'), lambda p, r: (p / "z.xml").symlink_to("/dev/zero")),
    ),
    # -- calibration files: [calib] -----------------------------------------------------------------
    Case(
        "calib-target-not-table",
        CAL,
        (CF, "calib.target"),
        write("calib.toml", CALIB_TOML.split("[calib]")[0] + "[calib]\ntarget = 5\n"),
    ),
    calib_table("target-cols-fraction", "calib.target.cols", "target", "cols = 2.5"),
    calib_table("poses-distance-zero", "calib.poses.distance_m", "poses", "distance_m = [0.0, 1.0]"),
    calib_table("poses-distance-far", "calib.poses.distance_m", "poses", "distance_m = [1e6, 2e6]"),
    Case(
        "calib-rig-position-nan",
        CAL,
        (CF, "calib.rig[0].position_m"),
        write("calib.toml", CALIB_TOML + "[[calib.rig]]\nposition_m = [nan, 0.0, 0.0]\n"),
    ),
    Case(
        "calib-rig-rotation-huge",
        CAL,
        (CF, "calib.rig[0].rotation_deg"),
        write("calib.toml", CALIB_TOML + "[[calib.rig]]\nrotation_deg = [1e5, 0.0, 0.0]\n"),
    ),
    Case(
        "calib-scene-invalid",
        CAL,
        (CF, "camera.fx_px"),
        write("calib.toml", CALIB_TOML.replace("fx_px = 150.0", "fx_px = -150.0")),
    ),
    Case("calib-no-camera", CAL, (CF, "camera"), write("calib.toml", "[calib]\nviews = 1\n")),
]


@params(CASES)
def test_input_refused(case, tmp_path, capfd, monkeypatch):
    check_case(case, tmp_path, capfd, monkeypatch)
