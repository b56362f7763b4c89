"""The corner-reprojection term of ``lenssim.fit`` (issue 27's mixed objective for calibration):
detected image points of known world points, whose reprojection error is added to the
photometric residual.

Each corner i has a world point X_i (m) and its detected pixel x_i (OpenCV pixels: (0, 0) the
first pixel's centre). Its residual is (p(X_i; θ) − x_i)/σ, p the projection through the
parameters' camera (K, the pose's move, the OpenCV or fisheye coefficients:
:func:`lenssim.lens.distortion.pixels_from_rays`, the ground-truth projection that
``lenssim.project`` uses) and σ the detections' standard deviation (px). Its Jacobian is taken
by central differences of that closed-form projection (steps of 1e-3 px for K, in which the
pixels are linear, and 1e-6 for the coefficients and the pose's rad and m: against
``cv2.projectPoints``' analytic Jacobian within 1e-7 px per unit).

A corners file (``lenssim fit --corners FILE.json``) holds ``{"points_world_m": [[x, y, z], …],
"pixels": [[u, v], …]}`` (the same length, finite, at least 4), optionally ``"sigma_px"``; the
``corners`` of a view that ``lenssim calib verify DIR --detections FILE.json`` writes have that
form.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lenssim.base import inputfile
from lenssim.base.errors import UserError
from lenssim.camera.pose_delta import moved_pose
from lenssim.lens.distortion import MODELS, Distortion, pixels_from_rays
from lenssim.lens.warp_ad import POSE

#: The detections' standard deviation (px) when the file gives none: a sub-pixel detector's.
SIGMA_PX = 0.1
#: The parameters (by prefix) the corners' projection depends on, and those in px (their
#: central-difference step 1e-3 px, exact: the pixels are linear in them; the others' 1e-6).
INTRINSIC_PX = ("camera.fx_px", "camera.fy_px", "camera.principal_point_px.0", "camera.principal_point_px.1")
MOVES_PROJECTION = (*INTRINSIC_PX, "lens.distortion.", "camera.pose.")


@dataclasses.dataclass(frozen=True)
class Corners:
    """Detected corners: ``points_world_m`` (N, 3) m, ``pixels`` (N, 2) px, ``sigma_px`` (> 0)."""

    points_world_m: np.ndarray
    pixels: np.ndarray
    sigma_px: float = SIGMA_PX

    def __post_init__(self):
        X, x = np.asarray(self.points_world_m, np.float64), np.asarray(self.pixels, np.float64)
        if X.ndim != 2 or X.shape[1] != 3 or x.shape != (len(X), 2):
            raise ValueError(f"corners: points_world_m must be (N, 3) and pixels (N, 2) (got {X.shape}, {x.shape})")
        if len(X) < 4 or not (np.isfinite(X).all() and np.isfinite(x).all()):
            raise ValueError("corners: at least 4 corners, every coordinate finite")
        if not (np.isfinite(self.sigma_px) and self.sigma_px > 0):
            raise ValueError(f"corners: sigma_px must be > 0 (got {self.sigma_px})")
        object.__setattr__(self, "points_world_m", X)
        object.__setattr__(self, "pixels", x)


def read_corners(path: str | Path, view: int | None = None) -> Corners:
    """The corners of a corners file (the module docstring), or of view ``view`` of camera 0 in a
    ``lenssim calib verify --detections`` file; a :class:`UserError` naming the file and the key
    for anything else."""
    try:
        data = json.loads(inputfile.read_text(path))
    except (inputfile.NotReadable, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"--corners: {path}: not a readable JSON file ({exc})") from None
    if isinstance(data, dict) and isinstance(data.get("views"), list):  # calib verify's detections
        views = [v for v in data["views"] if isinstance(v, dict) and v.get("camera", 0) == 0]
        indices = [v.get("index") for v in views]
        if view is None or view not in indices:
            raise UserError(
                f"--corners-view: {path} holds the views {', '.join(map(str, indices)) or 'none'}; name one"
                + ("" if view is None else f" (not {view})")
            )
        data = views[indices.index(view)]
    elif view is not None:
        raise UserError(f"--corners-view: {path} is one set of corners, not a file of views")
    if not isinstance(data, dict) or "points_world_m" not in data or "pixels" not in data:
        raise UserError(f"--corners: {path}: needs the keys points_world_m and pixels")
    try:
        return Corners(
            np.asarray(data["points_world_m"], np.float64),
            np.asarray(data["pixels"], np.float64),
            float(data.get("sigma_px", SIGMA_PX)),
        )
    except (ValueError, TypeError) as exc:
        raise UserError(f"--corners: {path}: {str(exc).removeprefix('corners: ')}") from None


def project_with(scene, model: str, values: dict[str, float], points_world_m: np.ndarray) -> np.ndarray:
    """(N, 2) px: the pixels of ``points_world_m`` (N, 3) seen by ``scene``'s camera with the
    parameters ``values`` (the intrinsics, the pose's move from the scene's pose, the ``model``'s
    coefficients: "opencv" or "fisheye"), NaN where a point has no image."""
    camera = scene.camera
    K = np.array(
        [
            [values["camera.fx_px"], 0.0, values["camera.principal_point_px.0"]],
            [0.0, values["camera.fy_px"], values["camera.principal_point_px.1"]],
            [0.0, 0.0, 1.0],
        ]
    )
    R, t = moved_pose(camera.rotation, camera.translation, [values.get(name, 0.0) for name in POSE])
    coeffs = tuple(float(values[f"lens.distortion.{n}"]) for n in MODELS[model])
    points_camera = points_world_m @ R.T + t
    return pixels_from_rays(points_camera, K, (camera.width, camera.height), Distortion(model, coeffs))


def reprojection(
    corners: Corners, scene, model: str, values: dict[str, float], names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """(r (2N,), ∂r/∂parameter (2N, len(names))): the corners' reprojection residuals over σ at
    ``values`` and their Jacobian (central differences; 0 for a parameter the projection does not
    depend on: vignetting, the sensor); a ValueError where a corner has no image."""

    def residual(at: dict[str, float]) -> np.ndarray:
        return ((project_with(scene, model, at, corners.points_world_m) - corners.pixels) / corners.sigma_px).ravel()

    r = residual(values)
    if not np.isfinite(r).all():
        raise ValueError("corners: a corner has no image in the camera (behind it, or past the lens's field)")
    columns = []
    for name in names:
        if not name.startswith(MOVES_PROJECTION):  # vignetting, the sensor: the corners stay
            columns.append(np.zeros_like(r))
            continue
        h = 1e-3 if name in INTRINSIC_PX else 1e-6
        up, down = dict(values), dict(values)
        up[name] += h
        down[name] -= h
        columns.append((residual(up) - residual(down)) / (2 * h))
    return r, np.stack(columns, -1)
