"""Malformed input to ``lenssim calib make`` and ``calib verify``: every key of [calib],
[calib.target], [calib.poses] and [[calib.rig]], every flag, --set, the flags each sub-command
does not have. A value from the file is named as
``cal.toml: calib.<key>``, one from a flag by the flag; nothing is written (calib used to write
scene.toml and target/ before validating)."""

import json

import pytest
from cmd_helpers import CALIB, assert_refused, case, replaced

C = "calib make p/cal.toml -o out"


def cal(old, new):
    return {"cal.toml": replaced(CALIB, old, new)}


def target(extra, kind="checkerboard"):
    return cal(f'type = "{kind}"', f'type = "{kind}"\n{extra}')


def poses(extra):
    return cal("margin_px = 2.0", f"margin_px = 2.0\n{extra}")


def rig(table):
    return {"cal.toml": CALIB + "\n[[calib.rig]]\n" + table}


CASES = [
    # [calib]
    case("views-string", C, "cal.toml", "calib.views", files=cal("views = 2", 'views = "ten"')),
    case("views-zero", C, "cal.toml", "calib.views", files=cal("views = 2", "views = 0")),
    case("views-fraction", C, "cal.toml", "calib.views", files=cal("views = 2", "views = 2.5")),
    case("views-huge", C, "cal.toml", "calib.views", files=cal("views = 2", "views = 10000000")),
    case("seed-negative", C, "cal.toml", "calib.seed", files=cal("seed = 0", "seed = -1")),
    case("exr-not-bool", C, "cal.toml", "calib.exr", files=cal("seed = 0", 'seed = 0\nexr = "yes"')),
    case("unknown-calib-key", C, "cal.toml", "calib.viewz", files=cal("views = 2", "viewz = 2")),
    case(
        "calib-not-a-table",
        C,
        "cal.toml",
        "calib",
        files={"cal.toml": CALIB.split("[calib]")[0].replace("[render]", "calib = 3\n[render]")},
    ),
    # [calib.target]
    case("target-type", C, "cal.toml", "calib.target.type", files=cal('"checkerboard"', '"hexagons"')),
    case("target-cols-string", C, "cal.toml", "calib.target.cols", files=cal("cols = 4", 'cols = "four"')),
    case("target-rows-one", C, "cal.toml", "calib.target.rows", files=cal("rows = 3", "rows = 1")),
    case(
        "target-square-zero", C, "cal.toml", "calib.target.square_mm", files=cal("square_mm = 30.0", "square_mm = 0.0")
    ),
    case(
        "target-square-nan", C, "cal.toml", "calib.target.square_mm", files=cal("square_mm = 30.0", "square_mm = nan")
    ),
    case("target-border-zero", C, "cal.toml", "calib.target.border", files=target("border = 0")),
    case("target-black-above-white", C, "cal.toml", "calib.target.black", files=target("black = 0.9\nwhite = 0.5")),
    case("target-white-above-one", C, "cal.toml", "calib.target.white", files=target("white = 2.0")),
    case("target-bend-inf", C, "cal.toml", "calib.target.bend_mm", files=target("bend_mm = inf")),
    case("target-wave-string", C, "cal.toml", "calib.target.wave_mm", files=target('wave_mm = "1"')),
    case("target-wave-period-zero", C, "cal.toml", "calib.target.wave_period_mm", files=target("wave_period_mm = 0")),
    case("target-subdiv-zero", C, "cal.toml", "calib.target.subdiv", files=target("subdiv = 0")),
    case("target-unknown-key", C, "cal.toml", "calib.target.colour", files=target("colour = 1")),
    case(
        "target-radius-too-big",
        C,
        "cal.toml",
        "calib.target.radius_mm",
        files=cal('type = "checkerboard"', 'type = "circles"\nradius_mm = 20.0'),
    ),
    case(
        "charuco-dictionary",
        C,
        "cal.toml",
        "calib.target.dictionary",
        files=cal('type = "checkerboard"', 'type = "charuco"\ndictionary = "DICT_9X9_50"'),
    ),
    case(
        "charuco-bits-per-square",
        C,
        "cal.toml",
        "calib.target.bits_per_square",
        files=cal('type = "checkerboard"', 'type = "charuco"\nbits_per_square = 5'),
    ),
    case(
        "charuco-too-many-markers",
        C,
        "cal.toml",
        "calib.target.cols",
        files=cal('type = "checkerboard"\ncols = 4\nrows = 3', 'type = "charuco"\ncols = 20\nrows = 20'),
    ),
    case(
        "charuco-too-small",
        C,
        "cal.toml",
        "calib.target.cols",
        files=cal('type = "checkerboard"\ncols = 4\nrows = 3', 'type = "charuco"\ncols = 2\nrows = 3'),
    ),
    # [calib.poses]
    case("poses-tilt-90", C, "cal.toml", "calib.poses.max_tilt_deg", files=poses("max_tilt_deg = 90.0")),
    case("poses-roll-negative", C, "cal.toml", "calib.poses.max_roll_deg", files=poses("max_roll_deg = -1.0")),
    case("poses-distance-three", C, "cal.toml", "calib.poses.distance_m", files=poses("distance_m = [1, 2, 3]")),
    case("poses-distance-reversed", C, "cal.toml", "calib.poses.distance_m", files=poses("distance_m = [2.0, 1.0]")),
    case(
        "poses-distance-no-fit",
        C,
        "cal.toml",
        "calib.poses.distance_m",
        "no pose",
        files=poses("distance_m = [0.01, 0.02]"),
    ),
    case(
        "poses-margin-negative",
        C,
        "cal.toml",
        "calib.poses.margin_px",
        files=cal("margin_px = 2.0", "margin_px = -2.0"),
    ),
    case(
        "poses-partial-above-one", C, "cal.toml", "calib.poses.partial_fraction", files=poses("partial_fraction = 1.5")
    ),
    case("poses-coverage-zero", C, "cal.toml", "calib.poses.coverage_cells[0]", files=poses("coverage_cells = [0, 4]")),
    case("poses-unknown-key", C, "cal.toml", "calib.poses.tilt", files=poses("tilt = 3")),
    # [[calib.rig]]
    case("rig-position-wrong-length", C, "cal.toml", "calib.rig[0].position_m", files=rig("position_m = [0.1, 0.0]")),
    case(
        "rig-position-strings", C, "cal.toml", "calib.rig[0].position_m[0]", files=rig('position_m = ["a", "b", "c"]')
    ),
    case("rig-rotation-string", C, "cal.toml", "calib.rig[0].rotation_deg", files=rig('rotation_deg = "5"')),
    case("rig-unknown-key", C, "cal.toml", "calib.rig[0].pos", files=rig("pos = [0, 0, 0]")),
    case(
        "rig-set-bad-value",
        C,
        "cal.toml",
        "calib.rig[0].set.camera.fx_px",
        files=rig('set = { "camera.fx_px" = -5.0 }'),
    ),
    case(
        "rig-set-unknown-key", C, "cal.toml", "calib.rig[0].set.camera.fxx", files=rig('set = { "camera.fxx" = 5.0 }')
    ),
    case("rig-not-tables", C, "cal.toml", "calib.rig", files=cal("seed = 0", "seed = 0\nrig = 3")),
    # flags
    case("flag-views-not-int", C + " --views ten", "--views"),
    case("flag-views-zero", C + " --views 0", "--views"),
    case("flag-seed-negative", C + " --seed -1", "--seed"),
    case("flag-spp-zero", C + " --spp 0", "--spp"),
    case("flag-target-choice", C + " --target hexagons", "--target"),
    case("flag-pattern-size-one-number", C + " --pattern-size 9", "--pattern-size"),
    case("flag-pattern-size-not-numbers", C + " --pattern-size a,b", "--pattern-size"),
    case("flag-pattern-size-fraction", C + " --pattern-size 9.5,6", "--pattern-size"),
    case("flag-pattern-size-charuco-too-small", C + " --target charuco --pattern-size 2,2", "--pattern-size"),
    case("flag-square-zero", C + " --square-mm 0", "--square-mm"),
    case("flag-square-nan", C + " --square-mm nan", "--square-mm"),
    case("flag-bend-inf", C + " --bend-mm inf", "--bend-mm"),
    case("flag-wave-not-number", C + " --wave-mm abc", "--wave-mm"),
    case("flag-max-tilt-deg-95", C + " --max-tilt-deg 95", "--max-tilt-deg"),
    case("flag-distance-m-one", C + " --distance-m 1", "--distance-m"),
    case("flag-distance-m-reversed", C + " --distance-m 2,1", "--distance-m"),
    case("flag-distance-m-no-fit", C + " --distance-m 0.01,0.02", "--distance-m", "no pose"),
    case("flag-margin-negative", C + " --margin-px -1", "--margin-px"),
    case("flag-partial-1.5", C + " --partial 1.5", "--partial"),
    case("flag-json-on-make", C + " --json", "unrecognized arguments: --json"),
    case("flag-dist-model-on-make", C + " --dist-model k3", "unrecognized arguments: --dist-model"),
    case("extra-argument", "calib make p/cal.toml extra", "extra"),
    case("missing-file", "calib make p/none.toml -o out", "none.toml", "not found"),
    case(
        "file-stem-names-no-folder",
        ["calib", "make", "p/bad name.toml"],
        "bad name.toml",
        "stem",
        "-o DIR",
        files={"bad name.toml": CALIB},
    ),
    # the spellings before the flags had units and calib had sub-commands: unknown now
    case("old-grid-flag", C + " --grid 9,6", "unrecognized arguments: --grid"),
    case("old-max-tilt-flag", C + " --max-tilt 30", "unrecognized arguments: --max-tilt"),
    case("old-distance-flag", C + " --distance 0.5,1", "unrecognized arguments: --distance"),
    case("old-file-without-make", "calib p/cal.toml -o out", "lenssim calib", "invalid choice", "make"),
    case("no-subcommand", "calib", "lenssim calib", "SUBCOMMAND"),
    case("set-without-equals", C + " --set camera.fx_px", "--set", "camera.fx_px"),
    case("set-unknown-key", C + " --set camera.fxx=3", "--set", "camera.fxx"),
    case("set-bad-type", C + " --set render.spp=many", "--set", "render.spp"),
    case("set-bad-toml", C + " --set camera.position=[0,0", "--set", "camera.position"),
    # calib verify
    case("verify-no-folder", "calib verify", "lenssim calib verify", "DIR"),
    case("verify-dist-model-choice", "calib verify p --dist-model cubic", "--dist-model"),
    case("verify-missing-folder", "calib verify p/nodir", "nodir"),
    case("verify-no-dataset", "calib verify p", "dataset.json"),
    case("verify-not-json", "calib verify p/ds", "dataset.json", "JSON", files={"ds/dataset.json": "{nope"}),
    case(
        "verify-foreign-json",
        "calib verify p/ds",
        "dataset.json",
        "format",
        files={"ds/dataset.json": json.dumps({"cameras": []})},
    ),
    case(
        "verify-image-outside",
        "calib verify p/ds",
        "dataset.json",
        "cameras[0].views[0].image",
        files={
            "ds/dataset.json": json.dumps(
                {
                    "format": "lenssim-calib-dataset/1",
                    "target": {},
                    "cameras": [
                        {
                            "index": 0,
                            "K": [],
                            "image_size": [4, 4],
                            "distortion": {},
                            "views": [{"image": "../../cal.toml"}],
                        }
                    ],
                }
            )
        },
    ),
    case("verify-dataset-flag", "calib verify p --views 3", "unrecognized arguments: --views"),
    case("verify-output-flag", "calib verify p -o out", "unrecognized arguments: -o"),
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_calib_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)
