"""Vanishing points and the horizon in the truth: K·R·d and (K·R)^-T·n, checked against far
points projected by the camera, and measured on rendered long parallel edges."""

import math

import numpy as np
import pytest

import lenssim
from lenssim.camera import vanishing
from lenssim.cli import main

W, H = 320, 240


def _scene_text(theta_deg, extra=""):
    """Two long emitting stripes on the ground (y = 0), parallel to d = (sin θ, 0, cos θ), seen
    from 1.5 m up, looking slightly down: their four edges meet at d's vanishing point."""
    th = math.radians(theta_deg)
    d = np.array([math.sin(th), 0.0, math.cos(th)])
    stripes = ""
    for x0 in (-0.6, 0.6):
        centre = np.array([x0, 0.0, 1.0]) + 100.0 * d  # 200 m long, starting 1 m ahead
        stripes += (
            f'[[objects]]\ntype = "rectangle"\nposition = [{float(centre[0])!r}, 0.0, {float(centre[2])!r}]\n'
            f"rotation_deg = [-90, {theta_deg!r}, 0]\nscale = [0.12, 100.0, 1.0]\n"
            'emitter = { radiance = 1.0 }\nmaterial = { type = "diffuse", reflectance = 0.0 }\n'
        )
    return (
        f"[render]\nspp = 64\n[camera]\nresolution = [{W}, {H}]\nfx_px = 300.0\n"
        "position = [0.0, 1.5, -4.0]\nlook_at = [0.0, 0.0, 10.0]\n" + extra + stripes
    ), d


def _edges(image):
    """Sub-pixel edge crossings (50 % of the stripe level) per row: {row: sorted list of u}."""
    out = {}
    for v in range(H):
        row = image[v]
        level = 0.5
        u = [
            i + (level - row[i]) / (row[i + 1] - row[i])
            for i in range(W - 1)
            if (row[i] - level) * (row[i + 1] - level) < 0
        ]
        out[v] = u
    return out


def _measured_vanishing_point(image):
    """Least-squares meeting point of the stripes' four edge lines, each fitted as u = a·v + b
    over the rows where all four edges are at least 3 px apart."""
    rows = {v: u for v, u in _edges(image).items() if len(u) == 4 and min(np.diff(u)) > 3.0}
    vs = np.array(sorted(rows))
    assert len(vs) > 40, "too few rows with four clean edges"
    A, b = [], []
    for k in range(4):
        us = np.array([rows[v][k] for v in vs])
        a, c = np.polyfit(vs, us, 1)  # u = a·v + c  →  1·u − a·v = c
        n = np.hypot(1.0, a)
        A.append([1.0 / n, -a / n])
        b.append(c / n)
    return np.linalg.lstsq(np.array(A), np.array(b), rcond=None)[0]


@pytest.mark.parametrize("theta_deg", [15.0, -20.0])
def test_rendered_parallel_edges_meet_at_the_truths_vanishing_point(tmp_path, theta_deg):
    text, d = _scene_text(theta_deg, extra=f"[truth]\ndirections = [[{d_str(theta_deg)}]]\n")
    path = tmp_path / "rails.toml"
    path.write_text(text)
    result = lenssim.render(lenssim.load(path))
    image = result.image.mean(axis=2)
    measured = _measured_vanishing_point(image)
    entry = result.truth["vanishing_points"][3]
    assert entry["name"] == "directions[0]" and np.allclose(entry["direction"], d)
    err = np.abs(measured - entry["pixel"]).max()
    print(f"theta {theta_deg}: measured {measured}, truth {entry['pixel']}, error {err:.4f} px")
    assert err < 0.15  # measured 0.016 px (15°) and 0.042 px (−20°), 320×240, 64 spp
    # on the horizon of the ground plane
    line = np.asarray(result.truth["horizon"]["line"])
    assert abs(line @ [*measured, 1.0]) < 0.15


def d_str(theta_deg):
    th = math.radians(theta_deg)
    return f"{math.sin(th)!r}, 0.0, {math.cos(th)!r}"


@pytest.mark.parametrize(
    "model_keys",
    ["", 'model = "thinlens"\nfocal_length_mm = 20\nsensor_width_mm = 24\nf_number = 4\nfocus_distance_m = 3\n'],
)
def test_far_points_converge_to_the_vanishing_point(tmp_path, model_keys):
    """An independent path: lenssim.project of X0 + s·d for a huge s."""
    path = tmp_path / "vp.toml"
    base = (
        f"[render]\nspp = 1\n[camera]\nresolution = [{W}, {H}]\n"
        + (model_keys or "fx_px = 280.0\nfy_px = 290.0\nprincipal_point_px = [150.3, 130.7]\nskew_px = 2.0\n")
        + "position = [0.3, 1.1, -2.0]\nlook_at = [-0.2, 0.1, 1.0]\nup = [0.1, 1, 0]\n"
        '[[lights]]\ntype = "constant"\n[truth]\ndirections = [[1, -0.2, 3], [-2, 0.5, 1]]\n'
        "ground_normal = [0, 2, 0.1]\n"
    )
    path.write_text(base)
    scene = lenssim.load(path)
    truth = lenssim.render(scene).truth
    cam = scene.camera
    points = truth["vanishing_points"]
    assert [p["name"] for p in points] == ["x", "y", "z", "directions[0]", "directions[1]"]
    for p in points:
        d = np.asarray(p["direction"])
        assert np.isclose(np.linalg.norm(d), 1.0)
        assert np.allclose(p["homogeneous"], cam.P[:, :3] @ d)
        far = cam.project(np.array([cam.centre + 1e9 * d, [0.5, 0.2, 0.1] + 1e9 * d]))
        if (cam.to_camera(cam.centre + d[None] * 1.0)[0, 2] - 0.0) > 0:  # in front: visible as a point
            assert np.abs(far - p["pixel"]).max() < 1e-5
    # the horizon holds the vanishing points of directions in the ground plane, and none other
    n = np.array([0, 2, 0.1]) / np.linalg.norm([0, 2, 0.1])
    line = np.asarray(truth["horizon"]["line"])
    assert np.allclose(truth["horizon"]["normal"], n) and np.isclose(np.hypot(*line[:2]), 1.0)
    in_plane = np.cross(n, [1.0, 0.0, 0.0])
    _, pix = vanishing.vanishing_point(cam.P[:, :3], in_plane)
    assert abs(line @ [*pix, 1.0]) < 1e-9
    _, off = vanishing.vanishing_point(cam.P[:, :3], [0.0, 1.0, 1.0])
    assert abs(line @ [*off, 1.0]) > 1.0


def test_parallel_to_the_image_plane_and_affine_cameras_are_at_infinity(tmp_path):
    path = tmp_path / "inf.toml"
    path.write_text(
        f"[render]\nspp = 1\n[camera]\nresolution = [{W}, {H}]\nfx_px = 300.0\n"
        'position = [0, 0, -3]\nlook_at = [0, 0, 0]\n[[lights]]\ntype = "constant"\n'
    )
    truth = lenssim.render(lenssim.load(path)).truth
    by_name = {p["name"]: p for p in truth["vanishing_points"]}
    assert by_name["x"]["pixel"] is None and by_name["y"]["pixel"] is None
    assert by_name["z"]["pixel"] == pytest.approx([(W - 1) / 2, (H - 1) / 2])
    ortho = lenssim.load(path, overrides=['camera.model="orthographic"', "camera.view_width_m=2.0"])
    truth = lenssim.render(ortho).truth
    assert all(p["pixel"] is None for p in truth["vanishing_points"])
    assert truth["horizon"]["line"] == [0.0, 0.0, 1.0]


@pytest.mark.parametrize(
    "value, key",
    [("[[0, 0, 0]]", "truth.directions[0]"), ("[[1, 2]]", "truth.directions[0]"), ('"up"', "truth.directions")],
)
def test_bad_truth_directions_are_named(tmp_path, capsys, value, key):
    path = tmp_path / "bad.toml"
    path.write_text(
        f"[camera]\nresolution = [8, 8]\nfx_px = 8.0\nposition = [0, 0, -1]\nlook_at = [0, 0, 0]\n"
        '[[lights]]\ntype = "constant"\n'
        f"[truth]\ndirections = {value}\n"
    )
    assert main(["render", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and key in err, err
    assert not (tmp_path / "out").exists()
