"""A small change of the camera's pose, as a 6-vector on SE(3), and where it moves each pixel's view
of a held scene: what :mod:`lenssim.lens.warp_ad` differentiates for ``camera.pose``.

The 6-vector δ = (ω, v): ω (rad, 3) a rotation vector and v (m, 3) a translation, both in the
camera frame (OpenCV: x right, y down, z forward). It moves the camera's world → camera map
X_c = R·X + t to X_c' = ΔR·X_c + v, ΔR = exp([ω]×) (Rodrigues), so R' = ΔR·R and t' = ΔR·t + v
(:func:`moved_pose`): a left perturbation, the Lie-algebra convention of Barfoot, *State
Estimation for Robotics* (2017), §7.1.

Each function is written once for numpy floats and for Dr.Jit arrays (AD arrays included): only
arithmetic, so the same code gives the float64 reference and the gradient.
"""

from __future__ import annotations

import math

import numpy as np


def delta_rotation(w0, w1, w2) -> list[list]:
    """ΔR = exp([ω]×) = I + A·[ω]× + B·[ω]×² for ω = (w0, w1, w2) rad (floats or arrays), as 3 rows
    of 3 entries. A = sin θ/θ and B = (1 − cos θ)/θ², θ = |ω|, by their Taylor series to θ⁶ (no
    division: exact at ω = 0 and differentiable there; the first term left out is θ⁸/9! in A,
    below 3e-14 up to θ = 0.1 rad and 1.1e-8 at 0.5 rad)."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    a = 1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 * (1.0 / 5040.0)))
    b = 0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0 - t2 * (1.0 / 40320.0)))
    w = (w0, w1, w2)
    skew = ((0.0, -w2, w1), (w2, 0.0, -w0), (-w1, w0, 0.0))
    return [
        [(1.0 if i == j else 0.0) + a * skew[i][j] + b * (w[i] * w[j] - (t2 if i == j else 0.0)) for j in range(3)]
        for i in range(3)
    ]


def moved_pose(R, t, delta) -> tuple[np.ndarray, np.ndarray]:
    """(R', t') world → camera after the move ``delta`` = (ω rad, v m) (6,), camera frame:
    R' = ΔR·R, t' = ΔR·t + v."""
    delta = np.asarray(delta, np.float64)
    dR = np.array(delta_rotation(*delta[:3]), np.float64)
    return dR @ np.asarray(R, np.float64), dR @ np.asarray(t, np.float64) + delta[3:]


def move_between(R0, t0, R1, t1) -> np.ndarray:
    """δ = (ω rad, v m) (6,) with :func:`moved_pose` (R0, t0, δ) = (R1, t1): ΔR = R1·R0ᵀ, its rotation
    vector ω (the inverse of Rodrigues, for |ω| < π), v = t1 − ΔR·t0."""
    dR = np.asarray(R1, np.float64) @ np.asarray(R0, np.float64).T
    axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])  # 2 sin θ · n
    sin_theta = 0.5 * float(np.linalg.norm(axis))
    cos_theta = 0.5 * (float(np.trace(dR)) - 1.0)
    theta = math.atan2(sin_theta, cos_theta)
    omega = axis * (0.5 if sin_theta < 1e-12 else theta / (2.0 * sin_theta))
    return np.concatenate([omega, np.asarray(t1, np.float64) - dR @ np.asarray(t0, np.float64)])


def reference_point(d, surface_point, surface_normal, delta, has_surface):
    """Where the moved camera's ray looks in the reference camera's frame: (X, Y, Z), to be
    projected as X/Z, Y/Z.

    ``d`` = (dx, dy, dz): the pixel's ray in the moved camera's frame (any length); ``delta``: the
    six entries of δ; ``surface_point`` / ``surface_normal`` (3 each, reference camera frame, m):
    the surface the pixel's ray meets at δ = 0, taken as its tangent plane (exact for a plane, to
    second order in the move for a curved surface); ``has_surface`` (bool array): where there is
    one. The ray leaves o = −ΔRᵀ·v along ΔRᵀ·d (the moved camera's frame seen from the
    reference's) and meets the plane at s = n·(P − o)/(n·ΔRᵀd); without a surface (a background
    at infinity) the point is the direction ΔRᵀ·d itself (a translation does not move it)."""
    dR = delta_rotation(*delta[:3])
    v = delta[3:]
    ray = [dR[0][k] * d[0] + dR[1][k] * d[1] + dR[2][k] * d[2] for k in range(3)]  # ΔRᵀ·d
    origin = [-(dR[0][k] * v[0] + dR[1][k] * v[1] + dR[2][k] * v[2]) for k in range(3)]  # −ΔRᵀ·v
    n, p = surface_normal, surface_point
    s = (n[0] * (p[0] - origin[0]) + n[1] * (p[1] - origin[1]) + n[2] * (p[2] - origin[2])) / (
        n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2]
    )
    return [_select(has_surface, origin[k] + s * ray[k], ray[k]) for k in range(3)]


def _select(mask, a, b):
    """``a`` where ``mask``, else ``b`` (numpy or Dr.Jit)."""
    if isinstance(mask, np.ndarray):
        return np.where(mask, a, b)
    import drjit as dr

    return dr.select(mask, a, b)
