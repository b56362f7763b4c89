"""``lenssim dof`` end to end: a sweep through the batch engine, measured blur vs thin-lens theory.

The slanted-edge targets of scenes/dof_targets.toml at six depths (0.7–4 m), 50 mm lens,
f/2 and f/5.6 focused at 1.0 and 1.4 m, 100 spp: every target blurred more than 2 px must
measure within 1 % of c = (f/N)·f·|z − z_f|/(z·(z_f − f)) / pitch, computed here again from
the frame's truth JSON (not from the CSV's own prediction).
"""

import json
from pathlib import Path

import pytest

from lenssim.cli import main
from lenssim.dof.study import read_csv

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "scenes" / "dof_targets.toml")
#: the study both tests run: two f-numbers, two focus distances, 100 spp
STUDY_ARGS = ["dof", SCENE, "--f-number", "2,5.6", "--focus-m", "1.0,1.4", "--spp", "100"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("dof")
    rc = main([*STUDY_ARGS, "-o", str(out), "--progress", "none"])
    assert rc == 0
    return out


def test_outputs(study):
    for i in range(4):
        for ext in ("exr", "png", "json"):
            assert (study / f"dof_{i:03d}.{ext}").is_file()
    for name in ("dof.csv", "dof.png", "contact_sheet.png", "manifest.jsonl", "dof_sweep.toml"):
        assert (study / name).is_file(), name
    from PIL import Image

    sheet = Image.open(study / "contact_sheet.png")
    assert sheet.width > 2 * 320 and sheet.height > 2 * 200  # 2 columns (f-number) × 2 rows (focus)


def test_measured_blur_matches_thin_lens_within_one_percent(study):
    rows = read_csv(study / "dof.csv")
    assert len(rows) == 4 * 6
    tested = 0
    worst = 0.0
    for r in rows:
        truth = json.loads((study / f"{r['frame']}.json").read_text())
        phys = truth["camera"]["physical"]
        f, n, s = phys["focal_length_m"], phys["f_number"], phys["focus_distance_m"]
        z = float(r["depth_m"])
        pred = (f / n) * f * abs(z - s) / (z * (s - f)) / phys["pixel_pitch_m"][0]
        assert float(r["predicted_px"]) == pytest.approx(pred, rel=1e-4)
        if pred > 2.0:
            err = abs(float(r["measured_px"]) / pred - 1)
            worst = max(worst, err)
            tested += 1
            assert err < 0.01, f"{r['frame']} {r['target']}: measured {r['measured_px']} vs {pred:.4f} px"
        elif pred == 0.0:
            assert float(r["measured_px"]) < 0.5  # the in-focus target is sharp
    assert tested >= 18
    print(f"\n{tested} targets > 2 px, worst |error| {100 * worst:.2f} %")


def test_rerun_resumes_without_rendering(study, capsys):
    before = (study / "manifest.jsonl").read_text()
    assert main([*STUDY_ARGS, "-o", str(study), "--progress", "none", "--no-plot"]) == 0
    assert (study / "manifest.jsonl").read_text() == before
    # a different sweep in the same folder is refused
    assert main(["dof", SCENE, "--f-number", "4", "-o", str(study), "--progress", "none"]) == 2
    assert "another DOF sweep" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--f-number", "2,abc"], "--f-number"),
        (["--focus-m", "-1"], "--focus-m"),
        (["--grid", "camera.f_numbr=2,4"], "camera.f_numbr"),
        (["--grid", "camera.f_number"], "--grid"),
        (["--grid", "camera.aperture_blades=0,2"], "camera.aperture_blades"),
        ([], "nothing to sweep"),
        (["--f-number", "2", "--spp", "0"], "--spp"),
    ],
)
def test_bad_input_one_line_exit_2_no_files(argv, needle, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["dof", SCENE, "-o", str(out)] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not out.exists()


def test_missing_scene(capsys):
    assert main(["dof", "nope.toml", "--f-number", "2"]) == 2
    assert "not found" in capsys.readouterr().err
