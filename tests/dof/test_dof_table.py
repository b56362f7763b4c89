"""DOF table: the photographers' formulas vs limits re-derived by solving c(z) = c_max numerically.

Independent reference: the thin-lens blur c(z) = (f/N)·f·|z − s| / (z·(s − f)) (the renderer's
CoC, lenssim.camera.thinlens) solved for c(z) = c with a bracketing root finder (scipy brentq):
the near and far limits of acceptable sharpness are its two roots around s, and the hyperfocal
distance is the focus distance whose far root goes to infinity, i.e. where c(∞) = (f/N)·f/(s − f)
equals c. Also the textbook identities: focused at H the near limit is H/2; H ≈ f²/(Nc) for f ≪ H.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from lenssim.camera import thinlens
from lenssim.cli import main
from lenssim.dof import table

CASES = [
    (0.05, 8.0, 3.0, 0.03e-3),
    (0.05, 1.4, 1.0, 0.0288e-3),
    (0.024, 2.8, 2.0, 0.02e-3),
    (0.2, 4.0, 10.0, 0.03e-3),
    (0.035, 16.0, 1.5, 0.015e-3),
    (0.085, 1.8, 0.9, 0.03e-3),
]


def roots(f, n, s, c):
    g = lambda z: thinlens.circle_of_confusion(z, f, n, s) - c  # noqa: E731
    near = brentq(g, f * 1.0000001, s, xtol=1e-15, rtol=1e-14)
    c_inf = (f / n) * f / (s - f)
    far = brentq(g, s, 1e9, xtol=1e-12, rtol=1e-14) if c_inf > c else math.inf
    return near, far


@pytest.mark.parametrize("f,n,s,c", CASES)
def test_near_far_limits_match_the_roots_of_the_coc_equation(f, n, s, c):
    near, far = roots(f, n, s, c)
    assert table.near_limit(s, f, n, c) == pytest.approx(near, rel=1e-3)
    if math.isinf(far):
        assert math.isinf(table.far_limit(s, f, n, c))
    else:
        assert table.far_limit(s, f, n, c) == pytest.approx(far, rel=1e-3)
    row = table.dof_table(f, [n], [s], c)[0]
    assert row.total_m == pytest.approx(far - near, rel=1e-3) if math.isfinite(far) else math.isinf(row.total_m)


@pytest.mark.parametrize("f,n,s,c", CASES)
def test_hyperfocal_is_where_the_far_limit_reaches_infinity(f, n, s, c):
    # c(∞) = (f/N)·f/(H − f) = c  ⇔  H = f²/(N·c) + f
    h_ref = brentq(lambda sf: (f / n) * f / (sf - f) - c, f * 1.0000001, 1e7, xtol=1e-12, rtol=1e-14)
    h = table.hyperfocal(f, n, c)
    assert h == pytest.approx(h_ref, rel=1e-3)
    assert table.near_limit(h, f, n, c) == pytest.approx(h / 2, rel=1e-12)
    assert math.isinf(table.far_limit(h, f, n, c)) and math.isinf(table.far_limit(2 * h, f, n, c))
    assert np.isfinite(table.far_limit(0.99 * h, f, n, c))


def test_arrays_and_default_coc():
    assert table.default_coc(0.036, 0.024) == pytest.approx(0.02884e-3, rel=1e-3)  # the "0.029 mm" of 35 mm
    s = np.array([1.0, 2.0, 100.0])
    far = table.far_limit(s, 0.05, 8.0, 0.03e-3)
    assert far.shape == (3,) and math.isinf(far[2]) and (table.near_limit(s, 0.05, 8.0, 0.03e-3) < s).all()


@pytest.mark.parametrize("bad", [dict(f_numbers=[0.0]), dict(focus=[0.01]), dict(coc=-1.0), dict(f_numbers=[math.nan])])
def test_bad_values_raise(bad):
    with pytest.raises(ValueError):
        table.dof_table(0.05, bad.get("f_numbers", [2.8]), bad.get("focus", [2.0]), bad.get("coc", 0.03e-3))


def test_table_command_prints_limits(capsys):
    assert (
        main(
            [
                "dof",
                "--table",
                "--focal-length-mm",
                "50",
                "--f-number",
                "8",
                "--focus-m",
                "3",
                "--coc-mm",
                "0.03",
                "--csv",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("focal_length_mm,f_number,focus_m")
    vals = dict(zip(lines[0].split(","), lines[1].split(","), strict=True))
    near, far = roots(0.05, 8.0, 3.0, 0.03e-3)
    assert float(vals["near_m"]) == pytest.approx(near, rel=1e-4)
    assert float(vals["far_m"]) == pytest.approx(far, rel=1e-4)
    assert main(["dof", "--table", "--focal-length-mm", "50"]) == 0  # default f-numbers, distances, CoC
    out = capsys.readouterr().out
    assert "f/1.4" in out and "f/16" in out and "0.0288 mm" in out


def test_table_from_scene_uses_its_lens_and_sensor(capsys):
    assert main(["dof", "scenes/dof_targets.toml", "--table"]) == 0
    out = capsys.readouterr().out
    assert "focal length 50 mm" in out and "f/2.8" in out and f"{math.hypot(36, 22.5) / 1500:.4f} mm" in out


@pytest.mark.parametrize(
    "argv,flag",
    [
        (["--focal-length-mm", "50", "--f-number", "2.8,x"], "--f-number"),
        (["--focal-length-mm", "50", "--focus-m", "0.01"], "--focus-m"),
        (["--focal-length-mm", "35,50"], "--focal-length-mm"),
        (["--focal-length-mm", "-5"], "--focal-length-mm"),
        (["--focal-length-mm", "50", "--coc-mm", "0"], "--coc-mm"),
        (["--focal-length-mm", "50", "--sensor-mm", "36by24"], "--sensor-mm"),
        ([], "--focal-length-mm"),
    ],
)
def test_table_bad_input_is_one_line_exit_2(argv, flag, capsys):
    assert main(["dof", "--table"] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err
