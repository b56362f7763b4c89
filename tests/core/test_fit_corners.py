"""``lenssim.fit`` with detected corners (issue 27's mixed objective): their reprojection error over
σ, squared, added to the photometric term (:mod:`lenssim.frame.corners`), and the corners file
that ``lenssim calib verify --detections`` writes and ``lenssim fit --corners`` reads.

- The corners' Jacobian equals that of ``cv2.projectPoints`` (OpenCV's own analytic derivatives
  with respect to fx, fy, cx, cy and k1): within 1e-7 relative.
- From the issue's full start (fx +5 %, cx +10 px, k1 +0.05, the pose 2° and 2.2 cm off), on the
  two-board corner target with 68 corners (the surface points of a pixel grid, their pixel
  centres + 0.05 px of noise): fx +0.0008 %, c +0.026 / −0.011 px, k1 0.45 %, 0.0023°, 0.055 mm
  (asked 0.1 %, 0.05 px, 1 %, 0.05°, 0.5 mm). The photometric term alone does not converge
  from there (``test_fit.py``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_fit import _corner, check_corner_fit

import lenssim
from lenssim.cli import main
from lenssim.frame.corners import Corners, project_with, reprojection
from lenssim.frame.grad import names_for, prepare, scene_at

PARAMS = ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1", "camera.pose"]


def _surface_corners(truth, sigma_px=0.05, seed=0) -> Corners:
    """World points where a grid of pixel centres' chief rays meet the target, at those pixel
    centres plus Gaussian noise of ``sigma_px``."""
    planes = lenssim.render(truth.with_overrides(['render.aovs=["position"]', "render.spp=1"])).aovs["position"]
    H, W = planes.shape[:2]
    v, u = np.mgrid[12 : H - 12 : 24, 16 : W - 16 : 32]
    points = planes[v.ravel(), u.ravel()].astype(np.float64)
    hit = np.isfinite(points).all(axis=1)
    pixels = np.stack([u.ravel(), v.ravel()], -1)[hit].astype(np.float64)
    noise = np.random.default_rng(seed).normal(0.0, sigma_px, pixels.shape)
    return Corners(points[hit], pixels + noise, sigma_px)


def test_the_corners_jacobian_is_opencvs():
    cv2 = pytest.importorskip("cv2")
    truth = _corner()
    corners = _surface_corners(truth)
    names = names_for(truth, ["camera.fx_px", "camera.fy_px", "camera.principal_point_px", "lens.distortion.k1"])
    values = prepare(truth).values
    r, J = reprojection(corners, truth, "opencv", values, names)
    cam = truth.camera
    rvec, _ = cv2.Rodrigues(cam.rotation)
    dist = np.array([values["lens.distortion.k1"], 0.0, 0.0, 0.0, 0.0])
    uv, jac = cv2.projectPoints(corners.points_world_m, rvec, cam.translation, cam.K, dist)
    assert np.allclose(r * corners.sigma_px, uv[:, 0].ravel() - corners.pixels.ravel(), atol=1e-9)
    # OpenCV's columns: rvec (3), tvec (3), fx, fy, cx, cy, k1, …
    assert np.allclose(J * corners.sigma_px, jac[:, [6, 7, 8, 9, 10]], rtol=1e-7, atol=1e-7)


def test_corners_bring_the_issues_full_start_into_the_basin():
    truth = _corner()
    target = lenssim.render(truth.with_overrides(["render.seed=7"]), stages=["lens_warp"]).image
    two = math.radians(2.0)
    move = dict(
        zip([f"camera.pose.{i}" for i in range(6)], (0.6 * two, -0.8 * two, 0.0, 0.012, -0.01, 0.012), strict=True)
    )
    start = scene_at(
        truth,
        {**move, "camera.fx_px": 410.0 * 1.05, "camera.principal_point_px.0": 171.15, "lens.distortion.k1": -0.07},
    )
    result = lenssim.fit(start, target, PARAMS, corners=_surface_corners(truth))
    check_corner_fit(scene_at(start, result.values), truth, fx_rel=1e-4, c_px=0.05, degrees=0.01, mm=0.2)


def test_the_projection_is_lenssims_ground_truth():
    truth = _corner()
    corners = _surface_corners(truth, sigma_px=1e-9)
    uv = project_with(truth, "opencv", prepare(truth).values, corners.points_world_m)
    assert np.abs(uv - corners.pixels).max() < 1e-3  # the position plane's points project to their pixel centres


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A one-view checkerboard dataset (320×240) and the corners calib verify detected in it."""
    folder = tmp_path_factory.mktemp("corners") / "set"
    sets = [
        "camera.resolution=[320,240]",
        "camera.fx_px=275",
        "camera.fy_px=274.5",
        "camera.principal_point_px=[160.8,119.65]",
    ]
    args = [
        "calib",
        "make",
        "scenes/calib_checkerboard.toml",
        "--views",
        "1",
        "--spp",
        "16",
        "-o",
        str(folder),
        "--quiet",
    ]
    assert main([*args, *[a for s in sets for a in ("--set", s)]]) == 0
    assert main(["calib", "verify", str(folder), "--detections", str(folder / "detections.json")]) == 0
    return folder


def test_lenssim_fit_takes_calib_verifys_detections(dataset, tmp_path, capsys):
    pytest.importorskip("cv2")
    detections = json.loads((dataset / "detections.json").read_text())
    view = detections["views"][0]
    assert view["points"] == "detected" and len(view["pixels"]) == len(view["points_world_m"]) >= 20
    pose = json.loads((dataset / "dataset.json").read_text())["cameras"][0]["views"][0]
    at = [f"camera.rotation={json.dumps(pose['R'])}", f"camera.translation={json.dumps(pose['t'])}"]
    common = ["fit", str(dataset / "scene.toml"), "--target", str(dataset / pose["exr"]), "--params", "camera.fx_px"]
    sets = [a for s in at for a in ("--set", s)]
    out = tmp_path / "fit"
    corners = ["--corners", str(dataset / "detections.json"), "--corners-view", "0"]
    assert main([*common, *sets, "--init", "camera.fx_px=283", *corners, "-o", str(out), "--quiet", "--no-plot"]) == 0
    fitted = json.loads((out / "fit.json").read_text())["fitted"]
    assert fitted["camera.fx_px"] == pytest.approx(275.0, rel=2e-3)
    capsys.readouterr()
    assert main([*common, *sets, "--corners", str(dataset / "detections.json"), "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--corners-view" in err and "views 0" in err and len(err.splitlines()) == 1
    assert main([*common, *sets, "--corners-view", "0", "-o", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.parametrize(
    "content, words",
    [
        ("{", "not a readable JSON"),
        ('{"pixels": [[0, 0]]}', "points_world_m and pixels"),
        ('{"points_world_m": [[0, 0, 1]], "pixels": [[0, 0]]}', "at least 4"),
        ('{"points_world_m": [[0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]], "pixels": [[0, 0]]}', "must be"),
    ],
)
def test_a_bad_corners_file_is_one_line(tmp_path, content, words):
    from lenssim.base.errors import UserError
    from lenssim.frame.corners import read_corners

    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(UserError, match=words):
        read_corners(path)
