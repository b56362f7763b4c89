"""Calibration datasets: targets, poses, truth, exports, and OpenCV recovering the truth.

Default tests render small (320×240 .. 640×480, few views, low spp); the full-size acceptance
check docs/calibration.md's figures come from (1280×960, 20 views) is marked slow.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from lenssim.calib import dlt, poses
from lenssim.calib.targets import Target, target_from_dict
from lenssim.camera.model import Camera
from lenssim.formats import colmap

cv2 = pytest.importorskip("cv2")

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "calib_checkerboard.toml"


def small(width, height, spp, fx=None):
    """Overrides that shrink scenes/calib_*.toml (1280×960, fx 1100) to width×height."""
    s = width / 1280
    return [
        f"camera.resolution=[{width}, {height}]",
        f"camera.fx_px={1100.0 * s}",
        f"camera.fy_px={1098.0 * s}",
        f"camera.principal_point_px=[{643.2 * s}, {478.6 * s}]",
        f"render.spp={spp}",
    ]


def build(tmp, scene=SCENE, views=4, w=320, h=240, spp=4, **kw):
    from lenssim.calib import dataset

    return dataset.build(
        scene,
        tmp,
        views=views,
        scene_overrides=small(w, h, spp) + kw.pop("extra", []),
        stream=open(os.devnull, "w"),
        **kw,
    )


# -- pure geometry ----------------------------------------------------------------------------
def test_object_points_follow_opencv_board_conventions():
    cb = Target("checkerboard", 9, 6, 0.03)
    p = cb.object_points()
    assert p.shape == (54, 3) and np.allclose(p[1], [0.03, 0, 0]) and np.allclose(p[9], [0, 0.03, 0])
    ac = Target("acircles", 4, 11, 0.02)
    assert np.allclose(ac.object_points()[4, :2], [0.02, 0.02])  # row 1 shifted by one spacing
    ch = Target("charuco", 7, 5, 0.04)
    ref = ch.charuco_board().getChessboardCorners()
    assert np.allclose(ch.object_points(), ref, atol=1e-7)


def test_charuco_texture_decodes_every_marker():
    t = Target("charuco", 7, 5, 0.04)
    tex = (t.texture() * 255).astype(np.uint8)
    big = cv2.resize(tex, None, fx=8, fy=8, interpolation=cv2.INTER_NEAREST)
    det = cv2.aruco.CharucoDetector(t.charuco_board())
    cc, ci, mc, mi = det.detectBoard(big)
    assert len(mi) == len(t.charuco_board().getIds()) and len(ci) == 24


def test_non_flat_target_points_lie_on_the_mesh(tmp_path):
    import trimesh

    t = target_from_dict(
        {
            "type": "checkerboard",
            "cols": 5,
            "rows": 4,
            "square_mm": 30,
            "bend_mm": 8,
            "wave_mm": 1,
            "wave_period_mm": 90,
        }
    )
    t.write_assets(tmp_path)
    mesh = trimesh.load(tmp_path / "target.obj", process=False)
    p = t.object_points()
    d = np.linalg.norm(np.asarray(mesh.vertices)[None] - p[:, None], axis=2).min(axis=1)
    assert d.max() < 1e-12 and np.ptp(p[:, 2]) > 2e-3


def test_dlt_recovers_projection_matrix_and_rejects_planar_points():
    rng = np.random.default_rng(1)
    K = np.array([[800, 0.5, 320.3], [0, 790, 241.1], [0, 0, 1]])
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("yx", [-0.3, 0.2]).as_matrix()  # about y, then the fixed x: Rx(0.2)·Ry(-0.3)
    t = np.array([0.05, -0.02, 1.2])
    P = K @ np.column_stack([R, t])
    X = rng.uniform(-0.2, 0.2, (30, 3))
    x = X @ P[:, :3].T + P[:, 3]
    x = x[:, :2] / x[:, 2:3]
    est = dlt.estimate_projection(X, x)
    assert np.allclose(est, P / P[2, 3], rtol=1e-8, atol=1e-8)
    Xp = X.copy()
    Xp[:, 2] = 0
    with pytest.raises(ValueError, match="coplanar"):
        dlt.estimate_projection(Xp, x)


def test_pose_sampling_is_seeded_inside_the_frame_and_covers_the_corners():
    cam = Camera("pinhole", 640, 480, np.array([[550.0, 0, 320], [0, 550, 240], [0, 0, 1]]), np.eye(3), np.zeros(3))
    t = Target("checkerboard", 9, 6, 0.03)

    def project(j, pc):
        uvw = pc @ cam.K.T
        return uvw[:, :2] / uvw[:, 2:3]

    opts = poses.PoseOptions(views=20, seed=3)
    a = poses.sample_poses(t, [(cam, np.eye(3), np.zeros(3))], project, opts)
    b = poses.sample_poses(t, [(cam, np.eye(3), np.zeros(3))], project, opts)
    assert all(np.array_equal(x["R"], y["R"]) and np.array_equal(x["t"], y["t"]) for x, y in zip(a, b, strict=True))
    uvs = []
    tilts = []
    for p in a:
        pc = t.object_points() @ p["R"].T + p["t"]
        uv = project(0, pc)
        assert uv.min() >= 19.5 and uv[:, 0].max() <= 640 - 20.5 and uv[:, 1].max() <= 480 - 20.5
        uvs.append(uv)
        tilts += [abs(x) for x in p["tilt_deg"]]
    assert max(tilts) > 35 and max(tilts) <= 45
    cov = poses.coverage_map(uvs, 640, 480, (8, 6))
    assert cov["corner_cells_covered"] >= 1 and cov["covered_fraction"] > 0.6
    partial = poses.sample_poses(
        t, [(cam, np.eye(3), np.zeros(3))], project, poses.PoseOptions(views=10, seed=3, partial_fraction=0.3)
    )
    assert sum(p["partial"] for p in partial) == 3


def test_colmap_quaternion_round_trip():
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [170, -20, 35], degrees=True).as_matrix()
    q = colmap.quaternion_from_matrix(R)
    assert np.allclose(Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix(), R, atol=1e-12)


# -- a small dataset: files, schema, exports --------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("calib") / "ds"
    data = build(out, views=3, w=320, h=240, spp=4)
    return out, data


def test_dataset_folder_and_json_schema(tiny):
    out, data = tiny
    for name in (
        "dataset.json",
        "dataset.yml",
        "colmap/cameras.txt",
        "colmap/images.txt",
        "colmap/points3D.txt",
        "images/0000.png",
        "images/0000.exr",
        "scene.toml",
    ):
        assert (out / name).is_file(), name
    d = json.loads((out / "dataset.json").read_text())
    assert d["camera"]["image_size"] == [320, 240]
    assert d["camera"]["distortion"]["dist_coeffs"][:2] == [-0.12, 0.03]
    assert d["target"]["type"] == "checkerboard" and len(d["target"]["object_points"]) == 54
    v = d["views"][0]
    assert {"R", "t", "image_points", "visible", "image"} <= set(v)
    assert all(v["visible"]) and "coverage" in d and len(d["coverage"]["counts"]) == 6
    # the 2D truth is lenssim.project through the view's own render truth
    import lenssim

    vt = json.loads((out / "images" / "0000.json").read_text())
    uv = lenssim.project(np.asarray(d["target"]["object_points"]), vt, channel="G")
    assert np.allclose(uv, v["image_points"])
    # and equals OpenCV's own projection with the recorded K and distortion
    K = np.asarray(d["camera"]["K"])
    ref, _ = cv2.projectPoints(
        np.asarray(d["target"]["object_points"]),
        np.asarray(v["rvec"]),
        np.asarray(v["t"]),
        K,
        np.asarray(d["camera"]["distortion"]["dist_coeffs"][:8]),
    )
    assert np.abs(ref.reshape(-1, 2) - uv).max() < 1e-6


def test_dataset_yml_reads_back_with_cv2_filestorage(tiny):
    out, data = tiny
    fs = cv2.FileStorage(str(out / "dataset.yml"), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    assert np.allclose(fs.getNode("camera_matrix").mat(), data["camera"]["K"])
    assert np.allclose(fs.getNode("distortion_coefficients").mat().ravel()[:2], [-0.12, 0.03])
    assert int(fs.getNode("nr_of_frames").real()) == 3 and int(fs.getNode("board_width").real()) == 9
    pts = fs.getNode("image_points").mat()
    assert pts.shape == (3 * 54, 2) and np.allclose(pts[:54], data["views"][0]["image_points"])
    ext = fs.getNode("extrinsic_parameters").mat()
    assert np.allclose(ext[1, 3:], data["views"][1]["t"])


def test_colmap_export(tiny):
    out, data = tiny
    cams = [ln for ln in (out / "colmap" / "cameras.txt").read_text().splitlines() if not ln.startswith("#")]
    f = cams[0].split()
    assert f[1] == "OPENCV" and f[2:4] == ["320", "240"]
    assert float(f[6]) == pytest.approx(data["camera"]["K"][0][2] + 0.5)
    imgs = [ln for ln in (out / "colmap" / "images.txt").read_text().splitlines() if not ln.startswith("#")]
    assert len(imgs) == 2 * 3 and imgs[0].split()[-1] == "images/0000.png"
    assert data["exports"]["colmap"] == "colmap/"
    pycolmap = pytest.importorskip("pycolmap")
    rec = pycolmap.Reconstruction()
    rec.read_text(str(out / "colmap"))  # COLMAP's own reader and camera model
    (camera,) = rec.cameras.values()
    for image in rec.images.values():
        truth = np.asarray(data["views"][image.image_id - 1]["image_points"]) + 0.5
        for p in image.points2D:
            uv = camera.img_from_cam(image.cam_from_world() * rec.points3D[p.point3D_id].xyz)
            assert np.abs(uv - truth[p.point3D_id - 1]).max() < 1e-9


def test_cli_calib_and_verify(tmp_path, capsys):
    from lenssim.cli import main

    out = tmp_path / "cli"
    rc = main(
        ["calib", "make", str(SCENE), "--views", "2", "-o", str(out), "--quiet", "--no-exr"]
        + sum((["--set", s] for s in small(320, 240, 4)), [])
    )
    assert rc == 0 and (out / "images" / "0001.png").is_file() and not (out / "images" / "0001.exr").exists()
    assert main(["calib", "make", str(SCENE), "--views", "2", "-o", str(out)]) == 2  # refuses to overwrite
    assert main(["calib", "verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fx" in text and "RMS" in text and "DLT" in text


# -- OpenCV recovers the truth ----------------------------------------------------------------
def test_opencv_recovers_truth_at_reduced_size(tmp_path):
    """640×480, 10 views, 16 spp, k1 = -0.12, k2 = 0.03, tilts up to 35° (the acceptance figures are
    for 1280×960; at 640×480 a 45° tilt leaves ~10 px squares on which findChessboardCornersSB
    misplaces a corner by up to 3 px)."""
    from lenssim.calib import verify

    build(tmp_path / "ds", views=10, w=640, h=480, spp=16, pose_overrides={"max_tilt_deg": 35.0})
    rep = verify.verify(tmp_path / "ds")
    r = rep["cameras"][0]
    rows = {row["param"]: row for row in r["table"]}
    print(verify.format_report(rep))
    assert r["views_detected"] == 10
    # measured 0.027 px, RMS 0.029 px with the saddle refinement (verify's default; SB alone: 0.061, 0.073)
    assert r["detection_mean_px"] < 0.06 and r["rms_px"] < 0.08
    # measured with the dataset's default sampler (ldsampler, calib.dataset.default_sampler), saddle-refined:
    # fx -0.079 %, fy -0.084 %, cx +0.15 px, cy +0.01 px, k1 -0.49 % (SB alone: -0.009 %, -0.024 %, +0.31 px,
    # +0.36 px, -0.66 %; stratified before: +0.080 %, +0.068 %, +0.02 px, +0.20 px, +0.15 %; seeded: the same
    # each run)
    assert abs(rows["fx"]["relative"]) < 3e-3 and abs(rows["fy"]["relative"]) < 3e-3
    assert abs(rows["cx"]["error"]) < 0.6 and abs(rows["cy"]["error"]) < 0.6
    assert abs(rows["k1"]["relative"]) < 9e-3
    assert rep["dlt"]["relative_error"] < 1e-9


@pytest.mark.slow
def test_acceptance_full_size(tmp_path):
    """The acceptance check: 1280×960, 20 views, noise-free, no defocus, moderate barrel distortion.

    Tilts up to 30°: beyond ~40° findChessboardCornersSB itself errs by 0.1–0.5 px on some corners
    (the same views rendered without any resampling, lens.mode = "rays", give the same errors, and
    cornerSubPix disagrees with SB there by as much), which is the detector, not the images.
    """
    from lenssim.calib import dataset, verify

    dataset.build(
        SCENE, tmp_path / "full", views=20, stream=open(os.devnull, "w"), pose_overrides={"max_tilt_deg": 30.0}
    )
    rep = verify.verify(tmp_path / "full")
    r = rep["cameras"][0]
    rows = {row["param"]: row for row in r["table"]}
    print(verify.format_report(rep))
    assert abs(rows["fx"]["relative"]) < 5e-4 and abs(rows["fy"]["relative"]) < 5e-4
    assert abs(rows["cx"]["error"]) < 0.2 and abs(rows["cy"]["error"]) < 0.2
    assert abs(rows["k1"]["relative"]) < 0.01
    # the goal of issue 15: 0.02 px; measured 0.0082 px mean, RMS 0.0089 px saddle-refined (SB alone ~0.025)
    assert r["rms_px"] <= 0.02 and r["detection_mean_px"] <= 0.02


@pytest.mark.slow
def test_stereo_rig_recovers_baseline(tmp_path):
    """scenes/calib_stereo.toml at 640×480, 8 views, 16 spp: the baseline within 0.5 %."""
    from lenssim.calib import verify

    data = build(tmp_path / "st", scene=ROOT / "scenes" / "calib_stereo.toml", views=8, w=640, h=480, spp=16)
    assert len(data["cameras"]) == 2 and data["rig"][0]["baseline_m"] == pytest.approx(0.12)
    fs = cv2.FileStorage(str(tmp_path / "st" / "dataset.yml"), cv2.FILE_STORAGE_READ)
    assert np.allclose(fs.getNode("T_01").mat().ravel(), data["rig"][0]["T"])
    rep = verify.verify(tmp_path / "st")
    s = rep["stereo"][0]
    assert abs(s["baseline_rel_error"]) < 5e-3 and s["rotation_error_deg"] < 0.5
