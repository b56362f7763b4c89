"""Camera poses in OpenCV's convention.

``X_cam = R · X_world + t`` with the camera frame x right, y down, z forward (OpenCV).
The world frame is right-handed, y up, metres. ``camera_from_world`` is the 4×4
``[[R, t], [0, 1]]``; ``world_from_camera`` its inverse.
"""

from __future__ import annotations

import numpy as np


def rotation_look_at(position, target, up) -> np.ndarray:
    """Rotation R (3×3, world→camera) of a camera at ``position`` looking at ``target``.

    ``up`` (world frame) is the direction that appears up in the image, i.e. the camera's
    −y axis lies in the plane of ``up`` and the viewing direction. Raises ``ValueError``
    when the viewing direction is zero or parallel to ``up``.
    """
    position, target, up = (np.asarray(a, dtype=np.float64) for a in (position, target, up))
    forward = target - position
    norm = np.linalg.norm(forward)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError("look_at equals position: no viewing direction")
    z_axis = forward / norm
    up_perp = up - np.dot(up, z_axis) * z_axis
    n_up = np.linalg.norm(up_perp)
    if n_up < 1e-9 * max(1.0, np.linalg.norm(up)):
        raise ValueError("up is parallel to the viewing direction")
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
    """Rotation matrix Rz·Ry·Rx for angles (degrees) about x, then y, then z (extrinsic)."""
    ax, ay, az = np.radians(np.asarray(angles_deg, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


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
