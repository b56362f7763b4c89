"""Camera poses in OpenCV's convention.

``X_cam = R · X_world + t`` with the camera frame x right, y down, z forward (OpenCV).
The world frame is right-handed, y up, metres. ``camera_from_world`` is the 4×4
``[[R, t], [0, 1]]``; ``world_from_camera`` its inverse.
"""

from __future__ import annotations

import numpy as np


class LookAtError(ValueError):
    """A look-at pose that defines no rotation; ``argument`` names the input at fault:
    ``"look_at"`` (it equals the position) or ``"up"`` (zero, or parallel to the viewing direction)."""

    def __init__(self, argument: str, message: str):
        super().__init__(message)
        self.argument = argument


def _unit(v: np.ndarray) -> tuple[np.ndarray, float]:
    """(v / |v|, |v|) computed without overflow or underflow (scaled by max |v_i| first);
    (v, 0.0) for a zero or non-finite vector."""
    scale = float(np.max(np.abs(v)))
    if not np.isfinite(scale) or scale == 0.0:
        return v, 0.0
    w = v / scale
    n = float(np.sqrt(np.dot(w, w)))
    return w / n, n * scale


def rotation_look_at(position, target, up) -> np.ndarray:
    """Rotation R (3×3, world→camera) of a camera at ``position`` looking at ``target``.

    ``up`` (world frame) is the direction that appears up in the image, i.e. the camera's
    −y axis lies in the plane of ``up`` and the viewing direction. Raises :class:`LookAtError`
    (a ``ValueError``) naming the argument at fault when the viewing direction is zero or not
    finite (``look_at``) or ``up`` is zero or parallel to it (``up``). Any finite inputs are
    safe: lengths are computed scaled, so 1e300 overflows nothing.
    """
    position, target, up = (np.asarray(a, dtype=np.float64) for a in (position, target, up))
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(target))):
        raise LookAtError("look_at", "position and look_at must be finite")
    with np.errstate(over="ignore"):
        forward = target - position
    z_axis, norm = _unit(forward)
    if norm == 0.0:
        reason = "look_at equals position" if np.all(forward == 0) else "look_at − position overflows"
        raise LookAtError("look_at", f"{reason}: no viewing direction")
    up_dir, n_up0 = _unit(up)
    if n_up0 == 0.0:
        raise LookAtError("up", f"must be a finite, non-zero direction (got {up.tolist()})")
    up_perp = up_dir - np.dot(up_dir, z_axis) * z_axis
    n_up = float(np.linalg.norm(up_perp))
    if n_up < 1e-9:
        raise LookAtError(
            "up",
            f"is parallel to the viewing direction look_at − position (up {up.tolist()}, "
            f"direction {z_axis.round(6).tolist()})",
        )
    y_axis = -up_perp / n_up  # image y points down
    x_axis = np.cross(y_axis, z_axis)
    return np.stack([x_axis, y_axis, z_axis])


def translation_from_position(rotation, position) -> np.ndarray:
    """t = −R·C for a camera centre C (world frame, metres)."""
    return -np.asarray(rotation, np.float64) @ np.asarray(position, np.float64)


def camera_centre(rotation, translation) -> np.ndarray:
    """C = −Rᵀ·t: the camera centre in the world frame (metres)."""
    return -np.asarray(rotation, np.float64).T @ np.asarray(translation, np.float64)


def camera_from_world(rotation, translation) -> np.ndarray:
    """The 4×4 rigid transform [[R, t], [0, 1]] (world → OpenCV camera frame)."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def world_from_camera(rotation, translation) -> np.ndarray:
    """The 4×4 inverse of :func:`camera_from_world` (OpenCV camera frame → world)."""
    r = np.asarray(rotation, np.float64)
    m = np.eye(4)
    m[:3, :3] = r.T
    m[:3, 3] = -r.T @ np.asarray(translation, np.float64)
    return m


def check_rotation(rotation, atol: float = 1e-6) -> np.ndarray:
    """Return ``rotation`` as float64 if it is a proper rotation (RᵀR = I, det = +1)."""
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3):
        raise ValueError(f"must be a 3×3 matrix, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("must be finite")
    if not np.allclose(r.T @ r, np.eye(3), atol=atol) or np.linalg.det(r) < 0:
        raise ValueError("must be a proper rotation matrix (orthonormal, det = +1)")
    return r


def euler_xyz_deg(angles_deg) -> np.ndarray:
    """Rotation matrix Rz·Ry·Rx for angles (degrees) about x, then y, then z (extrinsic: the
    fixed world axes), as ``scipy.spatial.transform.Rotation.from_euler("xyz", ...)``."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", np.asarray(angles_deg, dtype=np.float64), degrees=True).as_matrix()


def world_from_object(obj: dict) -> np.ndarray:
    """4×4 world_from_object = T(position) · R(rotation_deg: x, then y, then z) · S(scale) of a
    validated scene object (keys ``position``, ``rotation_deg``, ``scale``; each may be None)."""
    m = np.eye(4)
    if obj.get("scale") is not None:
        s = obj["scale"]
        m = np.diag(list(s if isinstance(s, list) else [s, s, s]) + [1.0])
    if obj.get("rotation_deg") is not None:
        r = np.eye(4)
        r[:3, :3] = euler_xyz_deg(obj["rotation_deg"])
        m = r @ m
    if obj.get("position") is not None:
        t = np.eye(4)
        t[:3, 3] = obj["position"]
        m = t @ m
    return m
