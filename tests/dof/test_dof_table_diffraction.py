"""``lenssim dof --table``'s diffraction columns against independent formulas.

References: the Airy diameter from the first zero of J1 (scipy.special.jn_zeros, not lenssim's
constant); the working f-number from Gauss's lens equation, v/D with 1/v = 1/f − 1/s; the
diffraction-limited f-number is the working f-number at which that diameter equals the CoC
(solved here with a root finder), the pixel criterion the one at which it spans two pixels.
A lens system's rows: the near/far limits as roots of the paraxial thick-lens blur, the working
f-number through the exit pupil (Gauss for the pupils and the focus plane), the thin-lens rows
at m_p = 1.
"""

import dataclasses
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


@pytest.mark.parametrize(
    "f,n,s,c,lam",
    [(0.05, 8.0, 3.0, 0.03e-3, 550e-9), (0.016, 22.0, 1.0, 0.01e-3, 465e-9), (0.1, 2.8, 0.5, 0.0288e-3, 610e-9)],
)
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
        brentq(lambda nn: airy_m(lam, nn) - 8e-6, 1e-3, 1e4, xtol=1e-12), rel=1e-9
    )


def test_rows_are_marked_from_the_limit_on():
    f, s, c = 0.05, 5.0, 0.0288e-3
    n_d = c / (AIRY * 550e-9)  # 21.46 (working)
    n_at_limit = n_d * (s - f) / s  # the nominal f-number whose working f-number is N_d
    rows = table.dof_table(f, [n_at_limit * 0.99, n_at_limit * 1.01], [s], c)
    assert [r.diffraction_limited for r in rows] == [False, True]


def test_text_table_keeps_its_lines_and_adds_the_limits(capsys):
    assert (
        main(["dof", "--table", "--focal-length-mm", "50", "--f-number", "2.8,22", "--focus-m", "2", "--pixel-um", "4"])
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "focal length 50 mm, acceptable CoC 0.0288 mm"
    assert f"diffraction-limited beyond f/{math.hypot(36, 24) / 1500e3 / (AIRY * 550e-9):.3g}" in lines[1]  # 21.5
    assert f"f/{8e-6 / (AIRY * 550e-9):.3g} for 4 µm pixels" in lines[1]  # 5.96
    assert lines[2].split()[:6] == ["f-number", "focus", "m", "near", "m", "far"]
    assert lines[3].split()[0] == "f/2.8" and not lines[3].endswith("*")
    assert lines[4].split()[0] == "f/22" and lines[4].endswith("*")  # N_w = 22.6 > 21.5
    assert lines[5].startswith("* diffraction-limited")


def test_csv_columns_and_the_scene_pitch(capsys):
    assert (
        main(
            [
                "dof",
                "scenes/dof_diffraction.toml",
                "--table",
                "--f-number",
                "4,22",
                "--focus-m",
                "1",
                "--wavelength-nm",
                "465",
                "--csv",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()
    rows = [dict(zip(lines[0].split(","), ln.split(","), strict=True)) for ln in lines[1:]]
    coc = math.hypot(0.512e-3, 0.384e-3) / 1500  # 128 × 96 px of 4 µm
    for r, n in zip(rows, (4.0, 22.0), strict=True):
        n_w = n * 1.0 / (1.0 - 0.016)
        assert float(r["wavelength_nm"]) == 465
        assert float(r["working_f_number"]) == pytest.approx(n_w, rel=1e-5)
        assert float(r["airy_mm"]) == pytest.approx(airy_m(465e-9, n_w) * 1e3, rel=1e-5)
        assert float(r["diffraction_limited_f_number"]) == pytest.approx(coc / (AIRY * 465e-9), rel=1e-5)
        assert float(r["pixel_limited_f_number"]) == pytest.approx(8e-6 / (AIRY * 465e-9), rel=1e-5)
        assert r["diffraction_limited"] == ("yes" if n_w >= coc / (AIRY * 465e-9) else "no")
    assert [r["diffraction_limited"] for r in rows] == ["yes", "yes"]  # a 0.43 µm CoC: f/0.4


@pytest.mark.parametrize(
    "argv,flag",
    [
        (["--table", "--focal-length-mm", "50", "--wavelength-nm", "0"], "--wavelength-nm"),
        (["--table", "--focal-length-mm", "50", "--wavelength-nm", "nan"], "--wavelength-nm"),
        (["--table", "--focal-length-mm", "50", "--pixel-um", "-4"], "--pixel-um"),
        (["--table", "--focal-length-mm", "50", "--pixel-um", "inf"], "--pixel-um"),
        (["scenes/dof_diffraction.toml", "--f-number", "4", "--wavelength-nm", "550"], "--wavelength-nm"),
        (["scenes/dof_diffraction.toml", "--f-number", "4", "--pixel-um", "4"], "--pixel-um"),
    ],
)
def test_bad_diffraction_flags_are_one_line_exit_2(argv, flag, capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["dof"] + argv + ["-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err and "Traceback" not in err
    assert not out.exists()


# -- a lens system's rows: the paraxial thick lens ------------------------------------------------


def lens_optics(m_p, efl=0.05, n=4.0):
    from lenssim.dof.thick import LensOptics

    a = efl / n
    return LensOptics(efl, a, m_p * a, efl * (1 - 1 / m_p), 550.0)


@pytest.mark.parametrize("m_p", [0.72, 1.0, 1.4])
def test_lens_rows_solve_the_thick_lens_blur(m_p):
    f, c = 0.05, 0.03e-3
    optics = lens_optics(m_p)
    for n in (2.8, 11.0):
        for s in (0.5, 3.0):
            row = table.lens_dof_table(optics, [n], [s], c)[0]
            o = dataclasses.replace(optics, entrance_pupil_diameter_m=f / n, exit_pupil_diameter_m=m_p * f / n)
            g = lambda z, o=o, s=s: o.blur_m(z, s) - c  # noqa: E731
            assert row.near_m == pytest.approx(brentq(g, f, s, xtol=1e-14), rel=1e-9)
            if math.isfinite(row.far_m):
                assert row.far_m == pytest.approx(brentq(g, s, 1e7, xtol=1e-12), rel=1e-8)
            # hyperfocal: focused there the far limit just reaches infinity
            h = row.hyperfocal_m
            assert math.isinf(o.far_limit_m(h * (1 + 1e-9), c)) and math.isfinite(o.far_limit_m(h * (1 - 1e-6), c))
            # working f-number through the exit pupil: Gauss for the pupils (EP at f(1 − 1/m_p) in
            # front of P, XP at f(1 − m_p) behind P') and for the focus plane (s_f = s + z_P − z_EP)
            u_ep = optics.principal_offset_m
            v_xp = 1 / (1 / f - 1 / u_ep) if u_ep else 0.0  # m_p = 1: both pupils in the principal planes
            v_img = 1 / (1 / f - 1 / (s + optics.principal_offset_m))
            assert v_xp == pytest.approx(f * (1 - m_p), abs=1e-15)
            assert row.working_f_number == pytest.approx((v_img - v_xp) / (m_p * f / n), rel=1e-9)


def test_lens_rows_with_unit_pupil_magnification_are_the_thin_lens_rows():
    thin = table.dof_table(0.05, [2.8, 8], [1.0, 5.0], 0.03e-3)
    thick = table.lens_dof_table(lens_optics(1.0), [2.8, 8], [1.0, 5.0], 0.03e-3)
    for a, b in zip(thin, thick, strict=True):
        for key in ("hyperfocal_m", "near_m", "far_m", "working_f_number", "airy_m"):
            assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-12), key
    with pytest.raises(ValueError):
        table.lens_dof_table(lens_optics(0.5), [4.0], [0.09], 0.03e-3)  # inside f/m_p = 0.1 m


def test_lens_scene_table_uses_the_thick_lens(capsys):
    assert main(["dof", "scenes/dof_lens.toml", "--table", "--f-number", "8", "--focus-m", "1", "--csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    r = dict(zip(lines[0].split(","), lines[1].split(","), strict=True))
    from lenssim import scene as scene_mod
    from lenssim.dof import thick

    optics = thick.from_lens(scene_mod.load("scenes/dof_lens.toml").camera.lens_system)
    assert float(r["pupil_magnification"]) == pytest.approx(optics.pupil_magnification, rel=1e-5)
    ref = table.lens_dof_table(optics, [8.0], [1.0], float(r["coc_mm"]) * 1e-3)[0]
    assert float(r["near_m"]) == pytest.approx(ref.near_m, rel=1e-5)
    assert optics.pupil_magnification > 1.05  # the double Gauss: not the thin lens
    thin = table.dof_table(optics.efl_m, [8.0], [1.0], float(r["coc_mm"]) * 1e-3)[0]
    assert abs(float(r["far_m"]) / thin.far_m - 1) > 1e-4
    assert main(["dof", "scenes/dof_lens.toml", "--table", "--f-number", "8", "--focus-m", "1"]) == 0
    assert "lens system: paraxial thick lens" in capsys.readouterr().out
