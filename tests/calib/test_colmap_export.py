"""The COLMAP text export read back by COLMAP itself (pycolmap): every camera model lenssim
writes reprojects the truth the way OpenCV projects it, shifted by COLMAP's +0.5 px."""

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lenssim.formats import colmap as export

pycolmap = pytest.importorskip("pycolmap")

W, H = 640, 480
K = np.array([[520.0, 0.0, 318.3], [0.0, 515.5, 241.7], [0.0, 0.0, 1.0]])
GRID = np.array([[x, y, 0.0] for y in np.linspace(-0.1, 0.1, 5) for x in np.linspace(-0.15, 0.15, 7)])


def _views(project):
    views = []
    for i, (angles, t) in enumerate(
        [((10, -20, 5), (0.02, -0.01, 0.6)), ((-25, 15, -40), (-0.03, 0.02, 0.7)), ((5, 30, 100), (0.0, 0.01, 0.5))]
    ):
        R = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
        uv = project(GRID, R, np.asarray(t))
        views.append(
            {
                "R": R.tolist(),
                "t": list(t),
                "image": f"images/{i:04d}.png",
                "image_points": uv.tolist(),
                "visible": [True] * len(GRID),
            }
        )
    return views


def _opencv(coeffs):
    def project(X, R, t):
        uv, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, np.asarray(coeffs, np.float64))
        return uv.reshape(-1, 2)

    return project


def _fisheye(coeffs):
    def project(X, R, t):
        uv, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), cv2.Rodrigues(R)[0], t, K, np.asarray(coeffs))
        return uv.reshape(-1, 2)

    return project


CASES = {
    "OPENCV": ("opencv", [-0.21, 0.07, 0.0012, -0.0008] + [0.0] * 8, _opencv),
    "FULL_OPENCV": ("opencv", [-0.21, 0.07, 0.0012, -0.0008, 0.01, 0.02, -0.01, 0.005] + [0.0] * 4, _opencv),
    "OPENCV_FISHEYE": ("fisheye", [0.05, -0.01, 0.003, -0.0005], _fisheye),
}


def _data(model, coeffs, projector, Kmat=K):
    cam = {
        "index": 0,
        "K": np.asarray(Kmat).tolist(),
        "image_size": [W, H],
        "distortion": {"model": model, "dist_coeffs": coeffs},
        "views": _views(projector(coeffs)),
    }
    return {"cameras": [cam], "target": {"object_points": GRID.tolist()}}


@pytest.mark.parametrize("colmap_model", CASES)
def test_colmap_reads_the_export_and_reprojects_the_truth(tmp_path, colmap_model):
    model, coeffs, projector = CASES[colmap_model]
    data = _data(model, coeffs, projector)
    export.write_colmap(tmp_path, data)
    rec = pycolmap.Reconstruction()
    rec.read_text(str(tmp_path))
    (camera,) = rec.cameras.values()
    assert camera.model_name == colmap_model and (camera.width, camera.height) == (W, H)
    assert camera.principal_point_x == pytest.approx(K[0, 2] + 0.5, abs=1e-12)
    assert len(rec.images) == 3 and len(rec.points3D) == len(GRID)
    worst = 0.0
    for image in rec.images.values():
        view = data["cameras"][0]["views"][image.image_id - 1]
        assert image.name == view["image"]
        truth = np.asarray(view["image_points"]) + 0.5  # COLMAP: top-left pixel centre at (0.5, 0.5)
        stored = np.array([p.xy for p in image.points2D])
        assert np.abs(stored - truth).max() < 1e-9
        for p in image.points2D:
            X = rec.points3D[p.point3D_id].xyz
            uv = camera.img_from_cam(image.cam_from_world() * X)
            worst = max(worst, float(np.abs(uv - truth[p.point3D_id - 1]).max()))
    assert worst < 1e-11, worst  # COLMAP's projection vs OpenCV's: measured 1.1e-13 px (float64 rounding)


@pytest.mark.parametrize(
    "change, reason",
    [
        (dict(K=[[520.0, 0.8, 318.3], [0, 515.5, 241.7], [0, 0, 1]]), "skew"),
        (dict(coeffs=[-0.2, 0, 0, 0, 0, 0, 0, 0, 0.001, 0, 0, 0]), "s1..s4"),
        (dict(model="poly3", coeffs=[]), "Lensfun"),
        (dict(model="double_sphere", coeffs=[0.1, 0.6]), "double-sphere"),
        (dict(model="equisolid", coeffs=[]), "double-sphere"),
        (dict(model="omni", coeffs=[0.8, 0.1, 0.0, 0.0, 0.0]), "Mei"),
    ],
)
def test_cameras_colmap_cannot_hold_are_refused_by_name(tmp_path, change, reason):
    data = _data(
        change.get("model", "opencv"),
        change.get("coeffs", [0.0] * 12),
        lambda c: _opencv([0.0] * 5),
        change.get("K", K),
    )
    why = export.colmap_unsupported(data)
    assert why is not None and reason in why
    with pytest.raises(export.ColmapUnsupported, match=reason.replace(".", r"\.")):
        export.write_colmap(tmp_path / "colmap", data)
    assert not (tmp_path / "colmap" / "cameras.txt").exists()
