"""Malformed input to ``lenssim render``: its flags, ``--set`` syntax, and the scene values the
hardening issue found accepted or answered with a traceback (non-image textures, zero scales,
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
    case("texture-not-an-image", R, "scene.toml", "objects[0].material.reflectance.file", "notimage.png",
         files=scene(SPHERE, SPHERE + '\nmaterial = { type = "diffuse", reflectance = '
                                      '{ type = "bitmap", file = "notimage.png" } }')),
    case("texture-truncated-png", R, "scene.toml", "objects[0].material.reflectance.file", "truncated.png",
         files=scene(SPHERE, SPHERE + '\nmaterial = { type = "diffuse", reflectance = '
                                      '{ type = "bitmap", file = "truncated.png" } }')),
    case("envmap-not-an-image", R, "scene.toml", "lights[0].file", "notimage.hdr",
         files=scene('type = "constant"', 'type = "envmap"\nfile = "notimage.hdr"')),
    # degenerate shapes
    case("mesh-scale-zero", R, "scene.toml", "objects[0].scale",
         files=scene(SPHERE, 'type = "mesh"\nfile = "mesh.obj"\nscale = 0') | {"mesh.obj": "v 0 0 0\nv 1 0 0\n"
                                                                                         "v 0 1 0\nf 1 2 3\n"}),
    case("sphere-scale-zero", R, "scene.toml", "objects[0].scale", files=scene(SPHERE, SPHERE + "\nscale = 0")),
    case("cube-scale-component-zero", R, "scene.toml", "objects[0].scale[1]",
         files=scene(SPHERE, 'type = "cube"\nscale = [1, 0, 1]')),
    case("scale-not-finite", R, "scene.toml", "objects[0].scale",
         files=scene(SPHERE, SPHERE + "\nscale = inf")),
    case("sphere-radius-effectively-zero", R, "scene.toml", "objects[0].radius",
         files=scene("radius = 0.5", "radius = 1e-30")),
    case("cylinder-p0-equals-p1", R, "scene.toml", "objects[0].p1",
         files=scene(SPHERE, 'type = "cylinder"\np0 = [0, 0, 0]\np1 = [0, 0, 0]\nradius = 0.2')),
    # coordinates and the pose
    case("position-1e308", R, "scene.toml", "camera.position[2]", "1e+12",
         files=scene("position = [0, 0, -2]", "position = [0, 0, 1e308]")),
    case("look-at-huge", R, "scene.toml", "camera.look_at[0]",
         files=scene("look_at = [0, 0, 0]", "look_at = [-1e300, 0, 0]")),
    case("object-position-huge", R, "scene.toml", "objects[0].position[0]",
         files=scene(SPHERE, SPHERE + "\nposition = [1e13, 0, 0]")),
    case("look-at-equals-position", R, "scene.toml", "camera.look_at",
         files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, -2]")),
    case("up-zero", R, "scene.toml", "camera.up",
         files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 0, 0]")),
    case("up-parallel-to-view", R, "scene.toml", "camera.up",
         files=scene("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 0, -5]")),
    case("spot-look-at-equals-position", R, "scene.toml", "lights[0].look_at",
         files=scene('type = "constant"', 'type = "spot"\nposition = [0, 1, 0]\nlook_at = [0, 1, 0]')),
    # values whose render cannot be finite
    case("fx-1e300", R, "scene.toml", "camera.fx_px",
         files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 1e300")),
    case("fx-1e-300", R, "scene.toml", "camera.fx_px",
         files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 1e-300")),
    case("cx-1e300", R, "scene.toml", "camera.cx_px",
         files=scene("focal_length_mm = 35.0\nsensor_width_mm = 36.0", "fx_px = 30.0\ncx_px = 1e300")),
    case("focal-over-tiny-pitch", R, "scene.toml", "camera.focal_length_mm",
         files=scene("sensor_width_mm = 36.0", "pixel_pitch_um = 1e-300")),
    case("f-number-tiny", R, "scene.toml", "camera.f_number",
         files=scene('model = "pinhole"', 'model = "thinlens"\nf_number = 1e-300\nfocus_distance_m = 2.0')),
    case("full-well-1e300", R, "scene.toml", "sensor.full_well_e",
         files=with_sensor(replaced(SENSOR, "full_well_e = 20000.0", "full_well_e = 1e300")) | {"qe.csv": "400,0.5\n700,0.5\n"}),
    case("gain-1e300", R, "scene.toml", "sensor.gain_dn_per_e",
         files=with_sensor(replaced(SENSOR, "gain_dn_per_e = 0.2", "gain_dn_per_e = 1e300"))),
    # sensor data files: both the scene and the data file are named
    case("qe-curve-binary", R, "scene.toml", "sensor.qe_curve", "qe.bin",
         files=with_sensor(replaced(SENSOR, '"qe.csv"', '"qe.bin"'))),
    case("sensor-file-with-binary-qe", R, "scene.toml", "sensor.file", "sensor.toml", "qe.bin",
         files={"scene.toml": SCENE + '\n[sensor]\nfile = "sensor.toml"\n',
                "sensor.toml": replaced(SENSOR, '"qe.csv"', '"qe.bin"')}),
    case("sensor-file-binary", R, "scene.toml", "sensor.file", "binary.toml",
         files={"scene.toml": SCENE + '\n[sensor]\nfile = "binary.toml"\n'}),
    case("sensor-file-bad-value", R, "scene.toml", "sensor.file", "sensor.toml", "sensor.read_noise_e",
         files={"scene.toml": SCENE + '\n[sensor]\nfile = "sensor.toml"\n',
                "sensor.toml": replaced(SENSOR, "read_noise_e = 3.0", "read_noise_e = -3.0")}),
    case("qe-curve-bad-row", R, "scene.toml", "sensor.qe_curve", "qe.csv", "line 3",
         files=with_sensor(SENSOR) | {"qe.csv": "400,0.5\n500,0.5\n600,x\n"}),
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_render_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)
