"""``lenssim dof --table``'s diffraction columns against independent formulas.

References: the Airy diameter from the first zero of J1 (scipy.special.jn_zeros, not lenssim's
constant); the working f-number from Gauss's lens equation, v/D with 1/v = 1/f − 1/s; the
diffraction-limited f-number is the working f-number at which that diameter equals the CoC
(solved here with a root finder), the pixel criterion the one at which it spans two pixels.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import jn_zeros

from lenssim.cli import main
from lenssim.dof import table

AIRY = 2 * jn_zeros(1, 1)[0] / np.pi


def airy_m(lam, n_working):
    return AIRY * lam * n_working


@pytest.mark.parametrize("f,n,s,c,lam", [(0.05, 8.0, 3.0, 0.03e-3, 550e-9), (0.016, 22.0, 1.0, 0.01e-3, 465e-9),
                                          (0.1, 2.8, 0.5, 0.0288e-3, 610e-9)])
def test_row_diffraction_columns(f, n, s, c, lam):
    row = table.dof_table(f, [n], [s], c, lam)[0]
    v = 1.0 / (1.0 / f - 1.0 / s)
    n_w = v / (f / n)
    assert row.working_f_number == pytest.approx(n_w, rel=1e-12)
    assert row.airy_m == pytest.approx(airy_m(lam, n_w), rel=1e-9)
    n_d = brentq(lambda nn: airy_m(lam, nn) - c, 1e-3, 1e4, xtol=1e-12)
    assert row.diffraction_limited_f_number == pytest.approx(n_d, rel=1e-9)
    assert row.diffraction_limited == (n_w >= n_d)
    assert table.pixel_limited_f_number(4e-6, lam) == pytest.approx(
        brentq(lambda nn: airy_m(lam, nn) - 8e-6, 1e-3, 1e4, xtol=1e-12), rel=1e-9)


def test_rows_are_marked_from_the_limit_on():
    f, s, c = 0.05, 5.0, 0.0288e-3
    n_d = c / (AIRY * 550e-9)  # 21.46 (working)
    n_at_limit = n_d * (s - f) / s  # the nominal f-number whose working f-number is N_d
    rows = table.dof_table(f, [n_at_limit * 0.99, n_at_limit * 1.01], [s], c)
    assert [r.diffraction_limited for r in rows] == [False, True]


def test_text_table_keeps_its_lines_and_adds_the_limits(capsys):
    assert main(["dof", "--table", "--focal-length-mm", "50", "--f-number", "2.8,22", "--focus-m", "2",
                 "--pixel-um", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "focal length 50 mm, acceptable CoC 0.0288 mm"
    assert f"diffraction-limited beyond f/{math.hypot(36, 24) / 1500e3 / (AIRY * 550e-9):.3g}" in lines[1]  # 21.5
    assert f"f/{8e-6 / (AIRY * 550e-9):.3g} for 4 µm pixels" in lines[1]  # 5.96
    assert lines[2].split()[:6] == ["f-number", "focus", "m", "near", "m", "far"]
    assert lines[3].split()[0] == "f/2.8" and not lines[3].endswith("*")
    assert lines[4].split()[0] == "f/22" and lines[4].endswith("*")  # N_w = 22.6 > 21.5
    assert lines[5].startswith("* diffraction-limited")


def test_csv_columns_and_the_scene_pitch(capsys):
    assert main(["dof", "scenes/dof_diffraction.toml", "--table", "--f-number", "4,22", "--focus-m", "1",
                 "--wavelength-nm", "465", "--csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = [dict(zip(lines[0].split(","), ln.split(","))) for ln in lines[1:]]
    coc = math.hypot(0.512e-3, 0.384e-3) / 1500  # 128 × 96 px of 4 µm
    for r, n in zip(rows, (4.0, 22.0)):
        n_w = n * 1.0 / (1.0 - 0.016)
        assert float(r["wavelength_nm"]) == 465
        assert float(r["working_f_number"]) == pytest.approx(n_w, rel=1e-5)
        assert float(r["airy_mm"]) == pytest.approx(airy_m(465e-9, n_w) * 1e3, rel=1e-5)
        assert float(r["diffraction_limited_f_number"]) == pytest.approx(coc / (AIRY * 465e-9), rel=1e-5)
        assert float(r["pixel_limited_f_number"]) == pytest.approx(8e-6 / (AIRY * 465e-9), rel=1e-5)
        assert r["diffraction_limited"] == ("yes" if n_w >= coc / (AIRY * 465e-9) else "no")
    assert [r["diffraction_limited"] for r in rows] == ["yes", "yes"]  # a 0.43 µm CoC: f/0.4


@pytest.mark.parametrize("argv,flag", [
    (["--table", "--focal-length-mm", "50", "--wavelength-nm", "0"], "--wavelength-nm"),
    (["--table", "--focal-length-mm", "50", "--wavelength-nm", "nan"], "--wavelength-nm"),
    (["--table", "--focal-length-mm", "50", "--pixel-um", "-4"], "--pixel-um"),
    (["--table", "--focal-length-mm", "50", "--pixel-um", "inf"], "--pixel-um"),
    (["scenes/dof_diffraction.toml", "--f-number", "4", "--wavelength-nm", "550"], "--wavelength-nm"),
    (["scenes/dof_diffraction.toml", "--f-number", "4", "--pixel-um", "4"], "--pixel-um"),
])
def test_bad_diffraction_flags_are_one_line_exit_2(argv, flag, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["dof"] + argv + ["-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err and "Traceback" not in err
    assert not out.exists()
