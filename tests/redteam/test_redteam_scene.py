"""Red-team corpus, scene files: every section of a scene given a malformed value.

Each case renders ``proj/scene.toml`` (``lenssim render SCENE -o OUT``) after its setup wrote a
bad scene; it must be refused: exit 2, one stderr line naming the scene file and the key, no
traceback, no file written anywhere (see rt_helpers)."""

from __future__ import annotations

from rt_helpers import RENDER_ARGV, Case, cam, check_case, exr_bytes, light, obj, params, ren, scene, steps, write

S = "{P}/scene.toml"


def C(id, names, setup, argv=RENDER_ARGV, **kw):
    """A scene case: ``names`` are the keys the line must name (the scene file is added)."""
    names = (names,) if isinstance(names, str) else tuple(names)
    return Case(id, argv, (S, *names), setup, **kw)


def top(text, key, id=None):
    return C(id or f"top-{key}", key, scene(top=text))


def camera(id, key, **changes):
    return C(f"camera-{id}", key, scene(camera=cam(**changes)))


def render(id, key, **changes):
    return C(f"render-{id}", key, scene(render=ren(**changes)))


def objects(id, key, text=None, **changes):
    return C(f"object-{id}", key, scene(objects=text if text is not None else obj(**changes)))


def material(id, key, mat):
    return objects(f"material-{id}", key, material=mat)


def lights(id, key, text=None, **changes):
    return C(f"light-{id}", key, scene(lights=text if text is not None else light(**changes)))


def lens(id, key, text):
    return C(f"lens-{id}", key, scene(extra=text))


def sensor(id, key, text, *more):
    """A [sensor] case; the camera has the f-number a sensor needs."""
    return C(f"sensor-{id}", key, steps(scene(camera=cam(f_number="4.0"), extra="[sensor]\n" + text), *more))


def truth(id, key, text):
    return C(f"truth-{id}", key, scene(extra="[truth]\n" + text))


THIN = dict(
    model='"thinlens"',
    fx_px=None,
    focal_length_mm="50.0",
    sensor_width_mm="36.0",
    f_number="2.8",
    focus_distance_m="2.0",
)
SPHERE_TEX = '{ type = "diffuse", reflectance = { type = "bitmap", file = "%s" } }'
DEEP = 3000

CASES = [
    # -- the top level ---------------------------------------------------------------------
    top("__class__ = 1", "__class__"),
    top('[__import__]\nos = "system"', "__import__"),
    top('__builtins__ = { eval = "1" }', "__builtins__"),
    top('name = "caf\\u00e9"', "name", "top-name-unicode"),
    top('name = "x*"', "name", "top-name-glob"),
    C("top-base-folder", "base", steps(scene(top='base = "d.xml"'), lambda p, r: (p / "d.xml").mkdir())),
    top("truth = []", "truth", "top-truth-not-table"),
    # -- malformed TOML ----------------------------------------------------------------------
    C("toml-syntax", (), write("scene.toml", "[camera\nresolution = [8, 6]\n")),
    C("toml-utf16", (), write("scene.toml", "[camera]\n".encode("utf-16"))),
    C("toml-nul-byte", (), write("scene.toml", "name = 'a'\x00\n")),
    C("toml-deep-arrays", (), write("scene.toml", "a = " + "[" * DEEP + "]" * DEEP + "\n")),
    C("toml-deep-inline-tables", (), write("scene.toml", "a = " + "{b = " * DEEP + "1" + "}" * DEEP + "\n")),
    C("toml-deep-tables", (), write("scene.toml", "[" + ".".join(["t"] * DEEP) + "]\n")),
    C("toml-only-comments", "camera", write("scene.toml", "# nothing here\n" * 10)),
    # -- [render] --------------------------------------------------------------------------------
    render("spp-huge-float", "render.spp", spp="1e30"),
    render("seed-int64", "render.seed", seed=str(2**63 - 1)),
    render("outputs-jpg", "render.outputs", outputs='["jpg"]'),
    render("outputs-path", "render.outputs", outputs='["../x.exr"]'),
    render("depth-without-exr", "render.outputs", depth_map="true", outputs='["png"]'),
    render("variant-path", "render.variant", variant='"../../lib/x"'),
    # -- [camera] --------------------------------------------------------------------------------
    camera("model-int", "camera.model", model="1"),
    camera("resolution-zero", "camera.resolution", resolution="[0, 6]"),
    camera("resolution-too-wide", "camera.resolution", resolution="[100000, 6]"),
    camera("resolution-no-memory", "camera.resolution", resolution="[65536, 65536]"),
    camera("fx-negative", "camera.fx_px", fx_px="-10.0"),
    camera("fx-inf", "camera.fx_px", fx_px="inf"),
    camera("fx-nan", "camera.fx_px", fx_px="nan"),
    camera("no-intrinsics", "camera.focal_length_mm", fx_px=None),
    camera("pitch-three", "camera.pixel_pitch_um", fx_px=None, focal_length_mm="50.0", pixel_pitch_um="[1, 2, 3]"),
    camera("cx-huge", "camera.cx_px", cx_px="1e10"),
    camera("skew-string", "camera.skew_px", skew_px='"0"'),
    camera("position-huge", "camera.position[0]", position="[1e13, 0.0, -2.0]"),
    camera(
        "rotation-reflection",
        "camera.rotation",
        position=None,
        look_at=None,
        rotation="[[-1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]",
        translation="[0.0, 0.0, 2.0]",
    ),
    camera(
        "rotation-nan",
        "camera.rotation",
        position=None,
        look_at=None,
        rotation="[[nan, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]",
        translation="[0.0, 0.0, 2.0]",
    ),
    camera("aperture-rotation-inf", "camera.aperture_rotation_deg", **THIN, aperture_rotation_deg="inf"),
    camera("thin-f-number-zero", "camera.f_number", **{**THIN, "f_number": "0.0"}),
    # -- [[objects]] ------------------------------------------------------------------------------
    objects("type-unknown", "objects[0].type", type='"teapot"'),
    objects("radius-negative", "objects[0].radius", radius="-1.0"),
    objects("scale-flat", "objects[0].scale[1]", type='"cube"', radius=None, scale="[1.0, 0.0, 1.0]"),
    objects("scale-string", "objects[0].scale", type='"cube"', radius=None, scale='"big"'),
    objects("scale-huge", "objects[0].scale", type='"cube"', radius=None, scale="1e300"),
    objects("cylinder-p0-alone", "objects[0].p1", type='"cylinder"', p0="[0.0, 0.0, 0.0]"),
    objects("dunder-key", "objects[0].__dict__", __dict__="{}"),
    objects("second-object", "objects[1].type", obj() + "\n" + obj(type='"blob"')),
    objects("mesh-name-nul", "objects[0].file", type='"mesh"', radius=None, file='"a\\u0000.obj"'),
    objects("mesh-name-newline", "objects[0].file", type='"mesh"', radius=None, file='"a\\nb.obj"'),
    C(
        "object-mesh-folder",
        "objects[0].file",
        steps(scene(objects=obj(type='"mesh"', radius=None, file='"d.obj"')), lambda p, r: (p / "d.obj").mkdir()),
    ),
    C(
        "object-mesh-dev-zero",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"z.obj"')),
            lambda p, r: (p / "z.obj").symlink_to("/dev/zero"),
        ),
    ),
    C(
        "object-mesh-fifo",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"f.obj"')),
            lambda p, r: __import__("os").mkfifo(p / "f.obj"),
        ),
    ),
    C(
        "object-mesh-dangling-link",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"l.obj"')),
            lambda p, r: (p / "l.obj").symlink_to(p / "nowhere.obj"),
        ),
    ),
    C(
        "object-mesh-empty",
        "objects[0].file",
        steps(scene(objects=obj(type='"mesh"', radius=None, file='"e.obj"')), write("e.obj", "")),
    ),
    C(
        "object-mesh-nan-vertex",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"n.obj"')),
            write("n.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
        ),
    ),
    C(
        "object-mesh-inf-vertex",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"i.obj"')),
            write("i.obj", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n"),
        ),
    ),
    C(
        "object-mesh-huge-vertex",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"h.obj"')),
            write("h.obj", "v 0 0 0\nv 1e300 0 0\nv 0 1 0\nf 1 2 3\n"),
        ),
    ),
    C(
        "object-mesh-face-out-of-range",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"o.ply"')),
            write(
                "o.ply",
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 999999\n",
            ),
        ),
    ),
    C(
        "object-mesh-ply-garbage",
        "objects[0].file",
        steps(scene(objects=obj(type='"mesh"', radius=None, file='"b.ply"')), write("b.ply", b"ply\n\x00\xff" * 50)),
    ),
    C(
        "object-mesh-ply-claims-billions",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"c.ply"')),
            write(
                "c.ply",
                "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
                "property float y\nproperty float z\nend_header\n",
            ),
        ),
    ),
    C(
        "object-mesh-glb-junk",
        "objects[0].file",
        steps(
            scene(objects=obj(type='"mesh"', radius=None, file='"j.glb"')), write("j.glb", b"glTF\x02\x00\x00\x00junk")
        ),
    ),
    C(
        "object-mesh-points-only",
        "objects[0].file",
        steps(scene(objects=obj(type='"mesh"', radius=None, file='"p.obj"')), write("p.obj", "v 0 0 0\nv 1 0 0\n")),
    ),
    # materials and textures
    material("key-of-other-type", "objects[0].material.alpha", '{ type = "diffuse", alpha = 0.1 }'),
    material("conductor-unknown", "objects[0].material.material", '{ type = "conductor", material = "Unobtainium" }'),
    material(
        "conductor-path", "objects[0].material.material", '{ type = "conductor", material = "../../../../etc/passwd" }'
    ),
    material("twosided-int", "objects[0].material.twosided", '{ type = "diffuse", twosided = 1 }'),
    material("alpha-zero", "objects[0].material.alpha", '{ type = "roughplastic", alpha = 0.0 }'),
    material("ior-negative", "objects[0].material.int_ior", '{ type = "dielectric", int_ior = -1.0 }'),
    material(
        "texture-no-type",
        "objects[0].material.reflectance.type",
        '{ type = "diffuse", reflectance = { color0 = 0.1 } }',
    ),
    material(
        "checker-unknown-key",
        "objects[0].material.reflectance.file",
        '{ type = "diffuse", reflectance = { type = "checkerboard", file = "tex.png" } }',
    ),
    C(
        "object-bitmap-huge-header",
        "objects[0].material.reflectance.file",
        steps(
            scene(objects=obj(material=SPHERE_TEX % "big.png")),
            lambda p, r: (p / "big.png").write_bytes(
                __import__("rt_helpers").png_bytes(100000, 100000, b"x\x9c\x03\x00")
            ),
        ),
    ),
    C(
        "object-bitmap-folder",
        "objects[0].material.reflectance.file",
        steps(scene(objects=obj(material=SPHERE_TEX % "d.png")), lambda p, r: (p / "d.png").mkdir()),
    ),
    C(
        "object-bitmap-dev-zero",
        "objects[0].material.reflectance.file",
        steps(scene(objects=obj(material=SPHERE_TEX % "z.png")), lambda p, r: (p / "z.png").symlink_to("/dev/zero")),
    ),
    C(
        "object-bitmap-empty",
        "objects[0].material.reflectance.file",
        steps(scene(objects=obj(material=SPHERE_TEX % "e.png")), write("e.png", b"")),
    ),
    C(
        "object-bitmap-exr-huge-window",
        "objects[0].material.reflectance.file",
        steps(scene(objects=obj(material=SPHERE_TEX % "w.exr")), write("w.exr", exr_bytes(claim=(100000, 100000)))),
    ),
    C(
        "object-bitmap-rgbe-huge",
        "objects[0].material.reflectance.file",
        steps(
            scene(objects=obj(material=SPHERE_TEX % "h.hdr")),
            write("h.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + b"\x02\x02\x00\x10" * 4),
        ),
    ),
    # emitters
    objects("emitter-no-radiance", "objects[0].emitter.radiance", emitter="{}"),
    objects("emitter-texture", "objects[0].emitter.radiance", emitter='{ radiance = { type = "checkerboard" } }'),
    objects("emitter-int", "objects[0].emitter", emitter="1"),
    objects("emitter-unknown-key", "objects[0].emitter.power", emitter="{ radiance = 1.0, power = 5 }"),
    objects("emitter-negative", "objects[0].emitter.radiance", emitter="{ radiance = [-1.0, 0.0, 0.0] }"),
    # -- [[lights]] -----------------------------------------------------------------------------
    lights("two-constant", "lights[1].type", light() + "\n" + light()),
    lights(
        "point-negative",
        "lights[0].intensity",
        type='"point"',
        radiance=None,
        position="[0.0, 1.0, 0.0]",
        intensity="-1.0",
    ),
    lights(
        "point-texture",
        "lights[0].intensity",
        type='"point"',
        radiance=None,
        position="[0.0, 1.0, 0.0]",
        intensity='{ type = "checkerboard" }',
    ),
    lights(
        "spot-beam-zero",
        "lights[0].beam_width_deg",
        type='"spot"',
        radiance=None,
        position="[0.0, 1.0, 0.0]",
        look_at="[0.0, 0.0, 0.0]",
        beam_width_deg="0.0",
    ),
    C(
        "light-envmap-pfm-short",
        "lights[0].file",
        steps(
            scene(lights=light(type='"envmap"', radiance=None, file='"s.pfm"')),
            write("s.pfm", b"PF\n4000 4000\n-1.0\n\0\0"),
        ),
    ),
    C(
        "light-envmap-rgbe-huge",
        "lights[0].file",
        steps(
            scene(lights=light(type='"envmap"', radiance=None, file='"h.hdr"')),
            write("h.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + b"\x02\x02\x00\x10" * 4),
        ),
    ),
    C(
        "light-envmap-bmp-huge",
        "lights[0].file",
        steps(
            scene(lights=light(type='"envmap"', radiance=None, file='"h.bmp"')),
            write(
                "h.bmp",
                b"BM"
                + (70).to_bytes(4, "little")
                + b"\0\0\0\0"
                + (54).to_bytes(4, "little")
                + (40).to_bytes(4, "little")
                + (100000).to_bytes(4, "little")
                + (100000).to_bytes(4, "little")
                + (1).to_bytes(2, "little")
                + (24).to_bytes(2, "little")
                + b"\0" * 24
                + b"\0" * 16,
            ),
        ),
    ),
    # -- [lens] ---------------------------------------------------------------------------------
    lens("supersample-five", "lens.supersample", "[lens]\nsupersample = 5"),
    lens(
        "axial-wavelength-bool",
        "lens.chromatic.wavelengths_nm",
        '[lens.chromatic]\nmodel = "axial"\nwavelengths_nm = [true, 550, 465]',
    ),
    lens("vignetting-optical-list", "lens.vignetting.optical", "[lens.vignetting]\noptical = [1, 2]"),
    # -- [sensor] ---------------------------------------------------------------------------------
    sensor("preset-path", "sensor.preset", 'preset = "../../../../etc/passwd"'),
    sensor("file-folder", "sensor.file", 'file = "sd.toml"', lambda p, r: (p / "sd.toml").mkdir()),
    sensor("file-includes-itself", "sensor.file", 'file = "loop.toml"', write("loop.toml", 'file = "loop.toml"\n')),
    sensor("file-deep", "sensor.file", 'file = "deep.toml"', write("deep.toml", "a = " + "[" * DEEP + "]" * DEEP)),
    sensor(
        "qe-curve-nan",
        "sensor.qe_curve",
        'preset = "sony_icx285al"\nqe_curve = "n.csv"',
        write("n.csv", "400,0.5\n500,nan\n"),
    ),
    sensor(
        "qe-curve-one-row",
        "sensor.qe_curve",
        'preset = "sony_icx285al"\nqe_curve = "o.csv"',
        write("o.csv", "400,0.5\n"),
    ),
    sensor(
        "qe-curve-folder",
        "sensor.qe_curve",
        'preset = "sony_icx285al"\nqe_curve = "q.csv"',
        lambda p, r: (p / "q.csv").mkdir(),
    ),
    sensor(
        "qe-curve-text-after-data",
        "sensor.qe_curve",
        'preset = "sony_icx285al"\nqe_curve = "t.csv"',
        write("t.csv", "400,0.5\nfive hundred,0.5\n"),
    ),
    # found when the render starts (the rendered bands depend on the variant): the line names the curve file
    Case(
        "sensor-qe-curve-outside-render",
        RENDER_ARGV,
        ("{P}/u.csv", "sensor.qe_curve"),
        steps(
            scene(camera=cam(f_number="4.0"), extra='[sensor]\npreset = "sony_icx285al"\nqe_curve = "u.csv"'),
            write("u.csv", "2000,0.5\n3000,0.5\n"),
        ),
    ),
    sensor("temperature", "sensor.temperature_c", 'preset = "sony_icx285al"\ntemperature_c = 1e4'),
    # -- [truth] ----------------------------------------------------------------------------------
    truth("directions-string", "truth.directions", 'directions = "x"'),
    truth("direction-zero", "truth.directions[0]", "directions = [[0.0, 0.0, 0.0]]"),
    truth("direction-two", "truth.directions[0]", "directions = [[1.0, 2.0]]"),
    truth("direction-nan", "truth.directions[0]", "directions = [[nan, 1.0, 0.0]]"),
    truth("ground-zero", "truth.ground_normal", "ground_normal = [0.0, 0.0, 0.0]"),
    truth("unknown-key", "truth.horizon", "horizon = 1"),
    truth("too-many", "truth.directions", "directions = [" + ", ".join(["[1.0, 0.0, 0.0]"] * 1001) + "]"),
]


@params(CASES)
def test_scene_refused(case, tmp_path, capfd, monkeypatch):
    check_case(case, tmp_path, capfd, monkeypatch)
