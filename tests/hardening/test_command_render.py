"""Malformed input to ``lenssim render``: its flags, ``--set`` syntax, and the scene values the
hardening review found accepted or answered with a traceback (non-image textures, zero scales,
huge coordinates, degenerate shapes, values whose render cannot be finite, bad sensor data files).
Each case: exit 2, one stderr line naming the file and key (or flag), nothing written."""

import pytest
from cmd_helpers import SCENE, SENSOR, assert_refused, case, replaced

SPHERE = 'type = "sphere"\nradius = 0.5'


def scene(old, new):
    return {"scene.toml": replaced(SCENE, old, new)}


def with_sensor(table):
    return {"scene.toml": SCENE + "\n[sensor]\n" + table}


R = "render p/scene.toml -o out"
CASES = [
    # flags (argparse: one line too)
    case("no-scene", "render", "lenssim render", "scene"),
    case("unknown-flag", R + " --bogus", "--bogus"),
    case("spp-not-a-number", R + " --spp many", "--spp"),
    case("spp-zero", R + " --spp 0", "--spp"),
    case("seed-negative", R + " --seed -1", "--seed"),
    case("seed-not-a-number", R + " --seed x", "--seed"),
    case("missing-scene-file", "render p/none.toml -o out", "none.toml", "not found"),
    # --set syntax
    case("set-without-equals", R + " --set camera.f_number", "--set", "camera.f_number"),
    case("set-empty-key", R + " --set =2", "--set", "empty key"),
    case("set-unknown-top-key", R + " --set camra.x=1", "--set", "camra"),
    case("set-unknown-key", R + " --set camera.f_numbr=2", "--set", "camera.f_numbr"),
    case("set-bad-type", R + " --set render.spp=many", "--set", "render.spp"),
    case("set-bad-toml-list", R + " --set camera.position=[1,2", "--set", "camera.position"),
    case("set-index-out-of-range", R + " --set objects.5.radius=1", "--set", "objects.5.radius"),
    # textures and environment maps that are not images
    case(
        "texture-not-an-image",
        R,
        "scene.toml",
        "objects[0].material.reflectance.file",
        "notimage.png",
        files=scene(
            SPHERE,
            SPHERE + '\nmaterial = { type = "diffuse", reflectance = { type = "bitmap", file = "notimage.png" } }',
        ),
    ),
    case(
        "texture-truncated-png",
        R,
        "scene.toml",
        "objects[0].material.reflectance.file",
        "truncated.png",
        files=scene(
            SPHERE,
            SPHERE + '\nmaterial = { type = "diffuse", reflectance = { type = "bitmap", file = "truncated.png" } }',
        ),
    ),
    case(
        "envmap-not-an-image",
        R,
        "scene.toml",
        "lights[0].file",
        "notimage.hdr",
        files=scene('type = "constant"', 'type = "envmap"\nfile = "notimage.hdr"'),
    ),
    # degenerate shapes
    case(
        "mesh-scale-zero",
        R,
        "scene.toml",
        "objects[0].scale",
        files=scene(SPHERE, 'type = "mesh"\nfile = "mesh.obj"\nscale = 0')
        | {"mesh.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"},
    ),
    case("sphere-scale-zero", R, "scene.toml", "objects[0].scale", files=scene(SPHERE, SPHERE + "\nscale = 0")),
    case(
        "cube-scale-component-zero",
        R,
        "scene.toml",
        "objects[0].scale[1]",
        files=scene(SPHERE, 'type = "cube"\nscale = [1, 0, 1]'),
    ),
    case("scale-not-finite", R, "scene.toml", "objects[0].scale", files=scene(SPHERE, SPHERE + "\nscale = inf")),
    case(
        "sphere-radius-effectively-zero",
        R,
        "scene.toml",
        "objects[0].radius",
        files=scene("radius = 0.5", "radius = 1e-30"),
    ),
    case(
        "cylinder-p0-equals-p1",
        R,
        "scene.toml",
        "objects[0].p1",
        files=scene(SPHERE, 'type = "cylinder"\np0 = [0, 0, 0]\np1 = [0, 0, 0]\nradius = 0.2'),
    ),
    # coordinates and the pose
    case(
        "position-1e308",
        R,
        "scene.toml",
        "camera.position[2]",
        "1e+12",
        files=scene("position = [0, 0, -2]", "position = [0, 0, 1e308]"),
    ),
    case(
        "look-at-huge",
        R,
        "scene.toml",
        "camera.look_at[0]",
        files=scene("look_at = [0, 0, 0]", "look_at = [-1e300, 0, 0]"),
    ),
    case(
        "object-position-huge",
        R,
        "scene.toml",
        "objects[0].position[0]",
        files=scene(SPHERE, SPHERE + "\nposition = [1e13, 0, 0]"),
    ),
    case(
        "look-at-equals-position",
        R,
        "scene.toml",
        "camera.look_at",
        files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, -2]"),
    ),
    case(
        "up-zero",
        R,
        "scene.toml",
        "camera.up",
        files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 0, 0]"),
    ),
    case(
        "up-parallel-to-view",
        R,
        "scene.toml",
        "camera.up",
        files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 0, -5]"),
    ),
    case(
        "spot-look-at-equals-position",
        R,
        "scene.toml",
        "lights[0].look_at",
        files=scene('type = "constant"', 'type = "spot"\nposition = [0, 1, 0]\nlook_at = [0, 1, 0]'),
    ),
    # values whose render cannot be finite
    case(
        "fx-1e300",
        R,
        "scene.toml",
        "camera.fx_px",
        files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 1e300"),
    ),
    case(
        "fx-1e-300",
        R,
        "scene.toml",
        "camera.fx_px",
        files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 1e-300"),
    ),
    case(
        "cx-1e300",
        R,
        "scene.toml",
        "camera.cx_px",
        files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 30.0\ncx_px = 1e300"),
    ),
    case(
        "focal-over-tiny-pitch",
        R,
        "scene.toml",
        "camera.focal_length_mm",
        files=scene("sensor_width_mm = 36.0", "pixel_pitch_um = 1e-300"),
    ),
    case(
        "f-number-tiny",
        R,
        "scene.toml",
        "camera.f_number",
        files=scene('model = "pinhole"', 'model = "thinlens"\nf_number = 1e-300\nfocus_distance_m = 2.0'),
    ),
    case(
        "full-well-1e300",
        R,
        "scene.toml",
        "sensor.full_well_e",
        files=with_sensor(replaced(SENSOR, "full_well_e = 20000.0", "full_well_e = 1e300"))
        | {"qe.csv": "400,0.5\n700,0.5\n"},
    ),
    case(
        "gain-1e300",
        R,
        "scene.toml",
        "sensor.gain_dn_per_e",
        files=with_sensor(replaced(SENSOR, "gain_dn_per_e = 0.2", "gain_dn_per_e = 1e300")),
    ),
    # sensor data files: both the scene and the data file are named
    case(
        "qe-curve-binary",
        R,
        "scene.toml",
        "sensor.qe_curve",
        "qe.bin",
        files=with_sensor(replaced(SENSOR, '"qe.csv"', '"qe.bin"')),
    ),
    case(
        "sensor-file-with-binary-qe",
        R,
        "scene.toml",
        "sensor.file",
        "sensor.toml",
        "qe.bin",
        files={
            "scene.toml": SCENE + '\n[sensor]\nfile = "sensor.toml"\n',
            "sensor.toml": replaced(SENSOR, '"qe.csv"', '"qe.bin"'),
        },
    ),
    case(
        "sensor-file-binary",
        R,
        "scene.toml",
        "sensor.file",
        "binary.toml",
        files={"scene.toml": SCENE + '\n[sensor]\nfile = "binary.toml"\n'},
    ),
    case(
        "sensor-file-bad-value",
        R,
        "scene.toml",
        "sensor.file",
        "sensor.toml",
        "sensor.read_noise_e",
        files={
            "scene.toml": SCENE + '\n[sensor]\nfile = "sensor.toml"\n',
            "sensor.toml": replaced(SENSOR, "read_noise_e = 3.0", "read_noise_e = -3.0"),
        },
    ),
    case(
        "qe-curve-bad-row",
        R,
        "scene.toml",
        "sensor.qe_curve",
        "qe.csv",
        "line 3",
        files=with_sensor(SENSOR) | {"qe.csv": "400,0.5\n500,0.5\n600,x\n"},
    ),
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_render_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)


def _images(folder):
    """One small valid image per format Mitsuba reads, written by independent writers."""
    import cv2
    import numpy as np
    import OpenEXR
    from PIL import Image

    rgb8 = (np.arange(4 * 8 * 3).reshape(4, 8, 3) * 2).astype(np.uint8)
    rgbf = rgb8.astype(np.float32) / 255.0
    for ext in ("png", "jpg", "bmp", "tga"):
        Image.fromarray(rgb8).save(folder / f"ok.{ext}")
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"RGB": rgbf}).write(
        str(folder / "ok.exr")
    )
    cv2.imwrite(str(folder / "ok.hdr"), rgbf)
    (folder / "ok.pfm").write_bytes(b"PF\n8 4\n-1.0\n" + rgbf[::-1].tobytes())
    return ["ok.png", "ok.jpg", "ok.bmp", "ok.tga", "ok.exr", "ok.hdr", "ok.pfm"]


def test_every_image_format_mitsuba_reads_is_accepted(tmp_path):
    """The header check refuses no image that Mitsuba's Bitmap reads (each read here too)."""
    import mitsuba as mi

    from lenssim.base.imagefile import image_problem
    from lenssim.rendering import engine
    from lenssim.scene.files import resolve_image

    engine.set_variant("auto")
    for name in _images(tmp_path):
        assert image_problem(tmp_path / name) is None, name
        assert resolve_image("s.toml", "k", name, tmp_path) == tmp_path / name
        assert list(mi.Bitmap(str(tmp_path / name)).size()) == [8, 4], name


def test_images_mitsuba_cannot_read_are_refused(tmp_path):
    """Damaged images and an EXR codec Mitsuba 3.9 cannot decode: Mitsuba fails on each, the
    header check names each."""
    import mitsuba as mi
    import numpy as np
    import OpenEXR

    from lenssim.base.imagefile import image_problem
    from lenssim.rendering import engine

    engine.set_variant("auto")
    _images(tmp_path)
    OpenEXR.File(
        {"compression": OpenEXR.ZSTD_COMPRESSION, "type": OpenEXR.scanlineimage},
        {"RGB": np.ones((4, 8, 3), np.float32)},
    ).write(str(tmp_path / "zstd.exr"))
    (tmp_path / "short.pfm").write_bytes((tmp_path / "ok.pfm").read_bytes()[:60])
    (tmp_path / "cut.png").write_bytes((tmp_path / "ok.png").read_bytes()[:50])
    (tmp_path / "text.png").write_text("not an image\n")
    (tmp_path / "empty.exr").write_bytes(b"")
    for name, words in (
        ("zstd.exr", "ZSTD"),
        ("short.pfm", "damaged PFM"),
        ("cut.png", "damaged PNG"),
        ("text.png", "not an image"),
        ("empty.exr", "not an image"),
    ):
        with pytest.raises(RuntimeError):
            mi.Bitmap(str(tmp_path / name))
        problem = image_problem(tmp_path / name)
        assert problem is not None and words in problem, (name, problem)


def test_look_at_is_exact_for_huge_and_tiny_coordinates():
    """rotation_look_at scales before it squares: 1e300 and 1e-300 offsets give the exact
    rotation of the unit case (it overflowed into 'look_at equals position')."""
    import numpy as np

    from lenssim.camera import frames

    unit = frames.rotation_look_at([0, 0, 0], [1.0, 0.5, 2.0], [0, 1, 0])
    for scale in (1e300, 1e-300):
        r = frames.rotation_look_at([0, 0, 0], np.array([1.0, 0.5, 2.0]) * scale, [0, scale, 0])
        assert np.allclose(r, unit, rtol=0, atol=1e-15)
    assert np.allclose(unit @ unit.T, np.eye(3), atol=1e-15)
    with pytest.raises(frames.LookAtError) as exc:
        frames.rotation_look_at([0, 0, 0], [0, 0, 1], [0, 0, 3])
    assert exc.value.argument == "up"
