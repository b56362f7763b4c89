"""``lenssim lens info`` and ``lenssim lens plot`` on the shipped lenses.

info: the text table and --json hold the truth's lens.system values (the same keys as a scene's
truth, the paraxial tables equal to paraxial_summary, the set-up equal to the scene camera's);
plot: every figure and lens_plot.json written, as one file set (nothing under a final name when
a write fails); bad files and flags: one line, exit 2, nothing printed or written.
"""

from __future__ import annotations

import errno
import json
import math
from pathlib import Path

import pytest

import lenssim
from lenssim.cli import main
from lenssim.lenssystem.paraxial import paraxial_summary
from lenssim.lenssystem.readers import load_lens
from lenssim.lenssystem.truth import system_truth

ROOT = Path(__file__).resolve().parents[2]
DGAUSS = ROOT / "lenses" / "dgauss50.toml"

SCENE = """\
[render]
spp = 1

[camera]
model = "lens"
lens_file = "{lens}"
resolution = [32, 24]
pixel_pitch_um = 40.0
position = [0.0, 0.0, -0.75]
look_at = [0.0, 0.0, 0.0]
{extra}

[[lights]]
type = "constant"
radiance = 1.0
"""


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _info_json(capsys, *flags):
    code, out, err = _run(["lens", "info", DGAUSS, "--json", *flags], capsys)
    assert code == 0, err
    return json.loads(out)


def _as_json(value):
    """``value`` as the command prints it (lenssim's JSON: inf as "inf"), read back."""
    from lenssim.base.jsonfile import dumps

    return json.loads(dumps(value))


def _keys(tree, prefix=""):
    if not isinstance(tree, dict):
        return {prefix}
    return {k for key, v in tree.items() for k in _keys(v, f"{prefix}.{key}")}


def _scene_lens(tmp_path, extra=""):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(lens=DGAUSS.as_posix(), extra=extra))
    return lenssim.load(path).camera.lens_system


# ----------------------------------------------------------------------------- info
def test_info_json_has_the_truths_keys_and_values(tmp_path, capsys):
    info = _info_json(capsys, "--focus-m", "2", "--f-number", "4")
    truth = system_truth(_scene_lens(tmp_path, "focus_distance_m = 2.0\nf_number = 4.0"))
    assert _keys(info) == _keys(truth) | {".field.angle_deg", ".field.image_height_mm", ".field.from"}
    assert info["state"] == _as_json(truth["state"])  # the same set-up as a render's
    assert info["prescription"] == _as_json(truth["prescription"])
    state = info["state"]
    assert state["f_number"] == 4.0 and state["focus_distance_mm"] == 2000.0
    p = load_lens(DGAUSS)
    for name, w in zip("RGB", (610.0, 550.0, 465.0), strict=True):
        expected = paraxial_summary(
            p,
            w,
            stop_semi_diameter_mm=state["stop_radius_mm"],
            sensor_z_mm=state["sensor_z_mm"],
            image_height_mm=info["field"]["image_height_mm"],
        )
        assert info["paraxial"][name] == _as_json(expected)


def test_info_json_at_infinity_and_one_wavelength(capsys):
    info = _info_json(capsys, "--wavelength-nm", "587.56")
    assert list(info["paraxial"]) == ["mono"] and info["wavelengths_nm"] == [587.56]
    assert info["state"]["focus_distance_mm"] is None
    table = info["paraxial"]["mono"]
    expected = paraxial_summary(
        load_lens(DGAUSS),
        587.56,
        stop_semi_diameter_mm=info["state"]["stop_radius_mm"],
        field_angle_deg=table["seidel"]["field_angle_deg"],
    )
    assert table == _as_json(expected)
    # the default Seidel field: the largest whose chief ray passes the semi-diameters
    assert info["field"]["angle_deg"] == pytest.approx(table["seidel"]["field_angle_deg"], abs=1e-4)
    assert 20.0 < info["field"]["angle_deg"] < 35.0


def test_info_text_prints_the_paraxial_values(capsys):
    code, out, err = _run(["lens", "info", DGAUSS, "--field-deg", "10"], capsys)
    assert code == 0 and not err
    info = _info_json(capsys, "--field-deg", "10")
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line and line[0].isalpha()}
    for label, path in (
        ("efl_mm", ("efl_mm",)),
        ("exit_pupil.diameter_mm", ("exit_pupil", "diameter_mm")),
        ("seidel.S3", ("seidel", "S3")),
        ("petzval_sum_per_mm", ("petzval_sum_per_mm",)),
    ):
        values = []
        for channel in "RGB":
            v = info["paraxial"][channel]
            for key in path:
                v = v[key]
            values.append(f"{v:.6g}")
        assert rows[label] == values, label
    assert rows["seidel.field_angle_deg"] == ["10"] * 3
    assert "11 surfaces, stop at surface 5" in out


BAD_DAT = "# a lens without a stop\n50 4 1.5 20\n-50 45 1 20\n"


@pytest.mark.parametrize(
    "argv, says",
    [
        (["lens", "info", "nope.toml"], "nope.toml: file not found"),
        (["lens", "info", "{tmp}/lens.txt"], "unknown lens file type '.txt'"),
        (["lens", "info", "{tmp}/bad.dat"], "bad.dat"),
        (["lens", "info", DGAUSS, "--f-number", "1"], "--f-number: f/1 is wider than the lens opens"),
        (["lens", "info", DGAUSS, "--f-number", "-2"], "--f-number: must be a finite number > 0"),
        (["lens", "info", DGAUSS, "--focus-m", "0.001"], "--focus-m: 0.001 m"),
        (["lens", "info", DGAUSS, "--focus-m", "-1"], "--focus-m: must be a number > 0 m"),
        (["lens", "info", DGAUSS, "--wavelength-nm", "100"], "--wavelength-nm: each must be within 300..2500 nm"),
        (["lens", "info", DGAUSS, "--wavelength-nm", "500,600"], "--wavelength-nm: give one wavelength or three"),
        (["lens", "info", DGAUSS, "--wavelength-nm", "green"], "--wavelength-nm: expected one or three"),
        (["lens", "info", DGAUSS, "--field-deg", "95"], "--field-deg: must be within 0..90"),
        (["lens", "info", DGAUSS, "--f-number", "four"], "argument --f-number: invalid float value"),
        (["lens", "plot", DGAUSS, "-o", "{tmp}/out", "--f-number", "1"], "--f-number: f/1 is wider"),
        (["lens", "plot", "{tmp}/bad.dat", "-o", "{tmp}/out"], "bad.dat"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, says):
    (tmp_path / "lens.txt").write_text("50 4 1.5 20\n")
    (tmp_path / "bad.dat").write_text(BAD_DAT)
    code, out, err = _run([str(a).format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2 and not out
    assert len(err.strip().splitlines()) == 1 and says in err, err
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- plot
def test_plot_writes_every_figure_and_the_summary(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from lenssim.lenssystem import lensplot

    out_dir = tmp_path / "plots"
    code, out, err = _run(
        ["lens", "plot", ROOT / "lenses" / "cooke-triplet.toml", "-o", out_dir, "--f-number", "11", "--focus-m", "3"],
        capsys,
    )
    assert code == 0, err
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == sorted(lensplot.FILES + (lensplot.SUMMARY,))
    for name in lensplot.FILES:
        assert (out_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out_dir / lensplot.SUMMARY).read_text())
    assert summary["files"] == {n: str(out_dir / n) for n in lensplot.FILES}
    assert summary["f_number"] == 11.0 and summary["focus_distance_m"] == 3.0
    assert summary["fields_deg"] == pytest.approx([0.0, 0.7 * summary["field_deg"], summary["field_deg"]])
    assert summary["distortion"]["percent"][0] == 0.0
    assert summary["relative_illumination"]["value"][0] == 1.0
    assert all(f["tangential"][0] == pytest.approx(1.0, abs=1e-12) for f in summary["mtf"]["fields"])
    i550 = summary["longitudinal_colour"]["wavelength_nm"].index(550.0)
    assert summary["longitudinal_colour"]["shift_mm"][i550] == 0.0
    assert all(w["rays"] > 1000 for s in summary["spots"] for w in s["by_wavelength"])


def test_plot_leaves_nothing_when_a_write_fails(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    saved = []
    real_savefig = Figure.savefig

    def failing_savefig(self, *args, **kwargs):
        if len(saved) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        saved.append(args[0])
        return real_savefig(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", failing_savefig)
    out_dir = tmp_path / "plots"
    code, out, err = _run(["lens", "plot", DGAUSS, "-o", out_dir, "--field-deg", "15"], capsys)
    assert code == 1 and "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert len(saved) == 3
    assert not out_dir.exists() or list(out_dir.iterdir()) == []  # no figure, no temporary file


def test_plot_without_matplotlib_is_one_line(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    code, out, err = _run(["lens", "plot", DGAUSS, "-o", tmp_path / "plots"], capsys)
    assert code == 2 and "needs matplotlib" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "plots").exists()


def test_plot_default_folder_is_named_by_the_lens(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(["lens", "plot", DGAUSS, "--field-deg", "10"], capsys)
    assert code == 0, err
    assert (tmp_path / "renders" / "dgauss50_lens" / "lens_plot.json").is_file()
    assert math.isclose(
        json.loads((tmp_path / "renders" / "dgauss50_lens" / "lens_plot.json").read_text())["field_deg"], 10.0
    )
