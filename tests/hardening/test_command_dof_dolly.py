"""Malformed input to ``lenssim dof`` (sweeps and --table) and ``lenssim dolly``: list flags
(duplicates, non-numbers, non-positive), --grid syntax, --set, workers/spp/seed, a scene the study
cannot measure. All refused before anything renders: exit 2, one line naming the flag or the file
and key, nothing written."""

import pytest
from cmd_helpers import REPO, SCENE, assert_refused, case, replaced

D = "dof p/dof.toml -o out --no-plot --f-number 2.8"
Y = "dolly p/dolly.toml -o out --frames 3"
DOLLY = (REPO / "scenes" / "dolly.toml").read_text()

DOF_CASES = [
    case("no-scene", "dof", "dof", "scene file"),
    case("missing-scene", "dof p/none.toml -o out --f-number 2.8", "none.toml", "not found"),
    case("nothing-to-sweep", "dof p/dof.toml -o out --no-plot", "nothing to sweep"),
    case("f-number-twice", "dof p/dof.toml -o out --no-plot --f-number 2.8,2.8", "--f-number", "twice"),
    case("f-number-zero", "dof p/dof.toml -o out --no-plot --f-number 0", "--f-number"),
    case("f-number-not-a-number", "dof p/dof.toml -o out --no-plot --f-number 2.8,abc", "--f-number", "abc"),
    case("f-number-empty-item", "dof p/dof.toml -o out --no-plot --f-number 2.8,", "--f-number"),
    case("focus-twice", D + " --focus-m 1,2,1.0", "--focus-m", "twice"),
    case("focus-negative", D + " --focus-m -1", "--focus-m"),
    case("focal-length-inf", D + " --focal-length-mm inf", "--focal-length-mm"),
    case("old-focus-flag", D + " --focus 1", "unrecognized arguments: --focus 1"),
    case("old-focal-length-flag", D + " --focal-length 50", "unrecognized arguments: --focal-length 50"),
    case("grid-without-equals", D + " --grid camera.aperture_blades", "--grid"),
    case("grid-empty-key", D + " --grid =0,5", "--grid"),
    case("grid-empty-value", D + " --grid camera.aperture_blades=0,,5", "--grid"),
    case("grid-value-twice", D + " --grid camera.aperture_blades=0,5,5", "--grid", "twice"),
    case("grid-key-twice", D + " --grid camera.aperture_blades=0,5 --grid camera.aperture_blades=6", "--grid", "twice"),
    case("grid-unknown-key", D + " --grid camera.f_numbr=1,2", "--grid", "camera.f_numbr"),
    case("grid-and-flag-same-key", D + " --grid camera.f_number=4,8", "--f-number", "--grid"),
    case("grid-bad-value", D + " --grid camera.aperture_blades=1", "camera.aperture_blades"),
    case("workers-zero", D + " --workers 0", "--workers"),
    case("workers-negative", D + " --workers -1", "--workers"),
    case("workers-huge", D + " --workers 100000", "--workers"),
    case("workers-not-int", D + " --workers many", "--workers"),
    case("spp-zero", D + " --spp 0", "--spp"),
    case("seed-negative", D + " --seed -5", "--seed"),
    case("coc-negative", D + " --coc-mm -0.03", "--coc-mm"),
    case("coc-nan", D + " --coc-mm nan", "--coc-mm"),
    case("progress-choice", D + " --progress loud", "--progress"),
    case("set-without-equals", D + " --set render.spp", "--set", "render.spp"),
    case("set-unknown-key", D + " --set camera.f_numbr=2", "--set", "camera.f_numbr"),
    case("set-bad-type", D + " --set render.spp=many", "--set", "render.spp"),
    case("set-bad-toml", D + " --set camera.position=[0,0", "--set", "camera.position"),
    case("table-flag-without-table", D + " --sensor-mm 36x24", "--sensor-mm", "--table"),
    case("not-a-thin-lens", "dof p/scene.toml -o out --no-plot --f-number 2.8", "scene.toml", "camera.model"),
    case(
        "no-edge-targets",
        "dof p/thin.toml -o out --no-plot --f-number 2.8",
        "thin.toml",
        "objects",
        files={
            "thin.toml": replaced(
                SCENE, 'model = "pinhole"', 'model = "thinlens"\nf_number = 2.0\nfocus_distance_m = 2.0'
            )
        },
    ),
    case("table-no-focal-length", "dof --table", "--focal-length-mm"),
    case("table-sensor-size", "dof --table --focal-length-mm 50 --sensor-mm 36", "--sensor-mm"),
    case("table-sensor-size-zero", "dof --table --focal-length-mm 50 --sensor-mm 0x24", "--sensor-mm"),
    case("table-focus-inside-focal-length", "dof --table --focal-length-mm 50 --focus-m 0.01", "--focus-m"),
    case("table-f-number-twice", "dof --table --focal-length-mm 50 --f-number 4,4", "--f-number", "twice"),
    case("table-focal-length-negative", "dof --table --focal-length-mm -50", "--focal-length-mm"),
    case(
        "table-two-focal-lengths",
        "dof --table --focal-length-mm 35,50",
        "--focal-length-mm",
        "--table",
        "one focal length",
    ),
    case("table-focal-length-not-a-number", "dof --table --focal-length-mm 5O", "--focal-length-mm", "5O"),
]

DOLLY_CASES = [
    case("no-scene", "dolly", "lenssim dolly", "scene"),
    case("missing-scene", "dolly p/none.toml -o out", "none.toml", "not found"),
    case("frames-one", "dolly p/dolly.toml -o out --frames 1", "--frames"),
    case("frames-huge", "dolly p/dolly.toml -o out --frames 1000000", "--frames"),
    case("frames-not-int", "dolly p/dolly.toml -o out --frames 2.5", "--frames"),
    case("fps-zero", Y + " --fps 0", "--fps"),
    case("fps-nan", Y + " --fps nan", "--fps"),
    case("end-distance-negative", Y + " --end-distance-m -1", "--end-distance-m"),
    case("end-distance-inf", Y + " --end-distance-m inf", "--end-distance-m"),
    case("old-end-distance-flag", Y + " --end-distance 5", "unrecognized arguments: --end-distance 5"),
    case("format-choice", Y + " --format avi", "--format"),
    case("subject-not-found", Y + " --subject nomatch", "dolly.toml", "nomatch"),
    case("subject-empty", ["dolly", "p/dolly.toml", "-o", "out", "--subject", ""], "--subject"),
    case("subject-is-background", Y + " --subject background", "--background", "--subject"),
    case("workers-zero", Y + " --workers 0", "--workers"),
    case("workers-huge", Y + " --workers 100000", "--workers"),
    case("spp-zero", Y + " --spp 0", "--spp"),
    case("set-without-equals", Y + " --set render.spp", "--set", "render.spp"),
    case("set-unknown-key", Y + " --set camera.f_numbr=2", "--set", "camera.f_numbr"),
    case("set-bad-type", Y + " --set render.spp=many", "--set", "render.spp"),
    case(
        "orthographic-camera",
        Y,
        "dolly.toml",
        "camera.model",
        files={
            "dolly.toml": DOLLY.replace('model = "thinlens"', 'model = "orthographic"\nview_width_m = 2.0')
            if 'model = "thinlens"' in DOLLY
            else DOLLY.replace('model = "pinhole"', 'model = "orthographic"\nview_width_m = 2.0')
        },
    ),
]


@pytest.mark.parametrize("c", DOF_CASES, ids=str)
def test_dof_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)


@pytest.mark.parametrize("c", DOLLY_CASES, ids=str)
def test_dolly_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)
