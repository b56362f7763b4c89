"""Lenses the loader accepts but that cannot focus where asked: refused in one line (exit 2)
naming the distance, where its image falls and the surface it falls before, with the range
the lens can focus; never a traceback.

The lens: a ball of radius R = 5 mm, index n = 2.2, the stop on its front surface (entrance
pupil at the front vertex, z = 0). Paraxially (principal planes at the centre) its focal
length is f = nR / (2(n − 1)) = 4.583 mm < R: light from infinity comes to a focus inside the
ball. An object at s from the centre images at s' = 1/(1/f − 1/s) from it; s' = R (the image
on the rear vertex) at s = 1/(1/f − 1/R) = 55 mm, i.e. 50 mm in front of the front vertex: the
lens focuses from its front vertex out to 0.05 m, no farther. A ball of n = 1.5 (f = 7.5 mm)
focuses from its front focal point (2.5 mm in front of the vertex) to infinity.
"""

from __future__ import annotations

import math

import pytest

from lenssim.cli import main
from lenssim.lenssystem.camera import entrance_pupil_z_mm, focusable_range_mm
from lenssim.lenssystem.readers import load_lens

R_MM = 5.0
SD_MM = 4.0


def ball_dat(n: float) -> str:
    """pbrt lens file: the stop (flat, in air) on the front vertex, then the ball (no dispersion)."""
    return f"0 0 0 {2 * SD_MM}\n{R_MM} {2 * R_MM} {n} {2 * SD_MM}\n{-R_MM} 2.5 1 {2 * SD_MM}\n"


def ball_toml(n: float) -> str:
    return (
        f"[[surfaces]]\nradius_mm = {R_MM}\nthickness_mm = {2 * R_MM}\nmedium = {{ n_d = {n}, V_d = 30.0 }}\n"
        f"semi_diameter_mm = {SD_MM}\nstop = true\n\n"
        f"[[surfaces]]\nradius_mm = {-R_MM}\nthickness_mm = 2.5\nsemi_diameter_mm = {SD_MM}\n"
    )


def ball_zmx(n: float) -> str:
    return (
        "MODE SEQ\nUNIT MM X W X CM MR CPMM\nSURF 0\n  TYPE STANDARD\n  DISZ INFINITY\n"
        f"SURF 1\n  STOP\n  TYPE STANDARD\n  CURV {1 / R_MM}\n  DISZ {2 * R_MM}\n"
        f'  GLAS ___BLANK 1 0 {n} 30 0 0 0\n  DIAM {SD_MM} 1 0 0 1 ""\n'
        f'SURF 2\n  TYPE STANDARD\n  CURV {-1 / R_MM}\n  DISZ 2.5\n  DIAM {SD_MM} 1 0 0 1 ""\n'
        "SURF 3\n  TYPE STANDARD\n  CURV 0\n"
    )


BALLS = {"ball.dat": ball_dat, "ball.toml": ball_toml, "ball.zmx": ball_zmx}
#: The ball's last surface as each format locates it.
LAST_SURFACE = {"ball.dat": "line 3", "ball.toml": "surfaces[1]", "ball.zmx": "line"}


def scene(lens_file: str, focus_m: float | None) -> str:
    focus = "" if focus_m is None else f"focus_distance_m = {focus_m!r}\n"
    return (
        '[render]\nspp = 1\n[camera]\nmodel = "lens"\n'
        f'lens_file = "{lens_file}"\nresolution = [16, 12]\nsensor_width_mm = 1.0\n{focus}'
        "position = [0, 0, -0.05]\nlook_at = [0, 0, 0]\n"
        '[[objects]]\ntype = "sphere"\nradius = 0.01\n[[lights]]\ntype = "constant"\n'
    )


def run(capsys, argv) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def refused_line(rc: int, out: str, err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and "Traceback" not in err and len(lines) == 1 and not out, (rc, err)
    return lines[0]


@pytest.mark.parametrize("name", sorted(BALLS))
@pytest.mark.parametrize("focus_m, said", [(None, "infinity (the default)"), (1.0, "1 m"), (1e6, "1e+06 m")])
def test_a_ball_lens_focused_beyond_its_reach_is_refused_in_one_line(
    tmp_path, capsys, monkeypatch, name, focus_m, said
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_text(BALLS[name](2.2))
    (tmp_path / "s.toml").write_text(scene(name, focus_m))
    line = refused_line(*run(capsys, ["render", "s.toml", "-o", "out"]))
    assert line.startswith(
        f"lenssim: error: s.toml: camera.focus_distance_m: {said} cannot be focused by {name}: "
        "its image would lie inside the lens"
    ), line
    assert LAST_SURFACE[name] in line and "allowed: from the front vertex to about 0.0" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", [["info"], ["info", "--json"], ["plot", "-o", "plots"]])
def test_lens_commands_refuse_the_default_focus_in_one_line(tmp_path, capsys, monkeypatch, command):
    pytest.importorskip("matplotlib") if command[0] == "plot" else None
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ball.toml").write_text(ball_toml(2.2))
    line = refused_line(*run(capsys, ["lens", command[0], "ball.toml", *command[1:]]))
    assert line.startswith("lenssim: error: --focus-m: infinity (the default) cannot be focused by ball.toml"), line
    line = refused_line(*run(capsys, ["lens", command[0], "ball.toml", "--focus-m", "0.2", *command[1:]]))
    assert line.startswith("lenssim: error: --focus-m: 0.2 m cannot be focused by ball.toml"), line
    assert not (tmp_path / "plots").exists()


def test_a_virtual_image_is_named_virtual(tmp_path, capsys, monkeypatch):
    """n = 1.5: an object nearer than the front focal point (2.5 mm) has a virtual image."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ball.dat").write_text(ball_dat(1.5))
    line = refused_line(*run(capsys, ["lens", "info", "ball.dat", "--focus-m", "0.001"]))
    assert "0.001 m cannot be focused by ball.dat: its image is virtual" in line, line
    assert "allowed: about 0.0025 m to infinity" in line, line


def gaussian_far_end_mm(n: float) -> float:
    """The farthest object (mm in front of the front vertex) a ball of index n images onto its
    rear vertex (module docstring); inf when it focuses infinity behind the ball (n < 2)."""
    f = n * R_MM / (2.0 * (n - 1.0))
    inverse = 1.0 / f - 1.0 / R_MM
    return math.inf if inverse <= 0 else 1.0 / inverse - R_MM


@pytest.mark.parametrize("n", [2.2, 2.05, 1.5, 1.8])
def test_the_focusable_range_is_the_ball_lens_formula(tmp_path, n):
    """Both ends against the Gaussian ball: the near end the front focal point f − R in front
    of the vertex (or the vertex itself), the far end the object imaged onto the rear vertex.
    Measured: the near-axis real rays agree to < 0.1 %; the bisection stops at 0.1 %."""
    path = tmp_path / "ball.dat"
    path.write_text(ball_dat(n))
    lens = load_lens(path)
    ep_z = entrance_pupil_z_mm(lens, 550.0)
    f = n * R_MM / (2.0 * (n - 1.0))
    ep_radius = f / 2.0
    near, far = focusable_range_mm(lens, 550.0, ep_z, ep_radius)
    assert ep_z == pytest.approx(0.0, abs=1e-9)
    assert near == pytest.approx(max(f - R_MM, 0.0), rel=3e-3, abs=1e-9)
    expected_far = gaussian_far_end_mm(n)
    if math.isinf(expected_far):
        assert math.isinf(far)
    else:
        assert far == pytest.approx(expected_far, rel=3e-3)


def test_a_ball_lens_within_its_range_renders(tmp_path, capsys, monkeypatch):
    """The same ball focused at 0.03 m (inside 0.05 m) renders, its sensor where the Gaussian
    ball puts the image, R + 1/(1/f − 1/(30 mm + R)) behind the front vertex (measured: 2e-6 mm
    from it)."""
    import json

    monkeypatch.chdir(tmp_path)
    (tmp_path / "ball.dat").write_text(ball_dat(2.2))
    (tmp_path / "s.toml").write_text(scene("ball.dat", 0.03))
    rc, _, err = run(capsys, ["render", "s.toml", "-o", "out"])
    assert rc == 0, err
    state = json.loads((tmp_path / "out" / "s.json").read_text())["lens"]["system"]["state"]
    f = 2.2 * R_MM / (2.0 * 1.2)
    assert state["focus_distance_mm"] == pytest.approx(30.0)
    assert state["sensor_z_mm"] == pytest.approx(R_MM + 1.0 / (1.0 / f - 1.0 / (30.0 + R_MM)), abs=2e-5)


def test_an_afocal_lens_is_refused_naming_the_lens_file(tmp_path, capsys, monkeypatch):
    """A glass plate (two flat surfaces) has no power: camera.lens_file, one line."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plate.toml").write_text(
        '[[surfaces]]\nradius_mm = 0\nthickness_mm = 5\nmedium = "N-BK7"\nsemi_diameter_mm = 4\nstop = true\n'
        "[[surfaces]]\nradius_mm = 0\nthickness_mm = 10\nsemi_diameter_mm = 4\n"
    )
    (tmp_path / "s.toml").write_text(scene("plate.toml", None))
    line = refused_line(*run(capsys, ["render", "s.toml", "-o", "out"]))
    assert line.startswith("lenssim: error: s.toml: camera.lens_file: plate.toml: the lens is afocal"), line
