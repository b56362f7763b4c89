"""COLMAP's text model of a calibration dataset: ``cameras.txt`` (OPENCV, FULL_OPENCV or
OPENCV_FISHEYE, see :func:`colmap_camera`; not written for Lensfun models, thin-prism s1..s4 or skew,
which COLMAP cannot hold), ``images.txt`` (world = target frame; quaternion of R target → camera
and t) and ``points3D.txt`` (the target points with their tracks). COLMAP puts the centre of the
top-left pixel at (0.5, 0.5): cx, cy and the 2D points are shifted by +0.5 px from OpenCV's."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.base.atomic import write_text


def quaternion_from_matrix(R) -> np.ndarray:
    """(qw, qx, qy, qz), unit, qw >= 0, of a rotation matrix (COLMAP's order)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, np.float64)).as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def _num(x) -> str:
    """A number as COLMAP's text reader takes it: the shortest round-trip decimal of a float."""
    return repr(float(x))


class ColmapUnsupported(ValueError):
    """The camera has a part no COLMAP camera model holds; the message says which."""


def colmap_camera(cam: dict) -> tuple[str, list[float]]:
    """COLMAP model name and PARAMS of a dataset camera (``dataset.json``'s ``cameras[j]``).

    COLMAP's models (colmap/src/colmap/sensor/models.h) and lenssim's distortion models:

    - ``opencv``/``none``: ``OPENCV`` (fx, fy, cx, cy, k1, k2, p1, p2), or ``FULL_OPENCV``
      (… k3, k4, k5, k6) when any of k3..k6 is non-zero; OpenCV's thin-prism s1..s4 have no
      COLMAP counterpart (its THIN_PRISM_FISHEYE is a fisheye model);
    - ``fisheye`` (cv2.fisheye): ``OPENCV_FISHEYE`` (fx, fy, cx, cy, k1, k2, k3, k4);
    - Lensfun models and a non-zero skew: no COLMAP model (:class:`ColmapUnsupported`).

    cx, cy move by +0.5 px: COLMAP puts the centre of the top-left pixel at (0.5, 0.5).
    """
    K = np.asarray(cam["K"], np.float64)
    if abs(K[0, 1]) > 0:
        raise ColmapUnsupported(f"skew K[0,1] = {K[0, 1]:g} px (COLMAP's camera models have no skew)")
    dist = cam.get("distortion") or {}
    model = dist.get("model", "none")
    coeffs = [float(c) for c in (dist.get("dist_coeffs") or [])]
    head = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5]
    if model == "fisheye":
        return "OPENCV_FISHEYE", head + (coeffs + [0.0] * 4)[:4]
    if model not in ("opencv", "none"):
        raise ColmapUnsupported(f"distortion model {model!r} (COLMAP has no Lensfun model)")
    c = (coeffs + [0.0] * 12)[:12]
    if any(c[8:12]):
        raise ColmapUnsupported("thin-prism coefficients s1..s4 (COLMAP has no OpenCV thin-prism model)")
    if any(c[4:8]):
        return "FULL_OPENCV", head + c[:8]
    return "OPENCV", head + c[:4]


def colmap_unsupported(data: dict) -> str | None:
    """Why the dataset's cameras cannot be written as a COLMAP model, or None when they can."""
    for cam in data["cameras"]:
        try:
            colmap_camera(cam)
        except ColmapUnsupported as why:
            return f"camera {cam['index']}: {why}"
    return None


def colmap_camera_line(cam_id: int, cam: dict) -> str:
    model, params = colmap_camera(cam)
    W, H = cam["image_size"]
    return f"{cam_id} {model} {int(W)} {int(H)} " + " ".join(_num(p) for p in params)


def write_colmap(folder, data: dict) -> None:
    """``cameras.txt``, ``images.txt``, ``points3D.txt`` (COLMAP text model); raises
    :class:`ColmapUnsupported` when a camera has no COLMAP model (check :func:`colmap_unsupported`)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cams = data["cameras"]
    obj = np.asarray(data["target"]["object_points"])
    cam_lines = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]  (lenssim truth; pixel centres +0.5)",
    ]
    img_lines = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
    ]
    tracks: dict[int, list[tuple[int, int]]] = {i: [] for i in range(len(obj))}  # point → (image id, index)
    image_id = 0
    for c in cams:
        cam_id = c["index"] + 1
        cam_lines.append(colmap_camera_line(cam_id, c))
        for v in c["views"]:
            image_id += 1
            q = quaternion_from_matrix(v["R"])
            t = v["t"]
            img_lines.append(f"{image_id} " + " ".join(_num(x) for x in (*q, *t)) + f" {cam_id} {v['image']}")
            pts = []
            uv = np.asarray(v["image_points"])
            k = 0
            for i, (ok, p) in enumerate(zip(v["visible"], uv, strict=True)):
                if ok:
                    pts.append(f"{_num(p[0] + 0.5)} {_num(p[1] + 0.5)} {i + 1}")
                    tracks[i].append((image_id, k))
                    k += 1
            img_lines.append(" ".join(pts))
    p_lines = [
        "# 3D point list with one line of data per point:",
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)",
    ]
    for i, X in enumerate(obj):
        tr = " ".join(f"{a} {b}" for a, b in tracks[i])
        p_lines.append(f"{i + 1} " + " ".join(_num(x) for x in X) + f" 0 0 0 0 {tr}".rstrip())
    write_text(folder / "cameras.txt", "\n".join(cam_lines) + "\n")
    write_text(folder / "images.txt", "\n".join(img_lines) + "\n")
    write_text(folder / "points3D.txt", "\n".join(p_lines) + "\n")
