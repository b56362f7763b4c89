"""Direct linear transformation (Hartley & Zisserman, alg. 7.1 and 4.2), with normalisation.

``estimate_projection(X, x)``: the 3×4 P (11 parameters, scaled to P[2,3] = 1) from n >= 6
non-coplanar 3D points X (n, 3) and their pixels x (n, 2). ``estimate_homography(Xp, x)``: the
3×3 H (8 parameters, H[2,2] = 1) of a plane. Both normalise the points (centroid at 0, mean
distance √2 / √3), solve the homogeneous system by SVD and undo the normalisation.
"""

from __future__ import annotations

import numpy as np


def _normaliser(p):
    p = np.asarray(p, np.float64)
    c = p.mean(axis=0)
    d = np.linalg.norm(p - c, axis=1).mean()
    s = np.sqrt(p.shape[1]) / d if d > 0 else 1.0
    T = np.eye(p.shape[1] + 1)
    T[:-1, :-1] *= s
    T[:-1, -1] = -s * c
    return T


def _h(p):
    return np.column_stack([p, np.ones(len(p))])


def is_coplanar(X, rel_tol=1e-6) -> bool:
    X = np.asarray(X, np.float64)
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return s[-1] <= rel_tol * s[0]


def estimate_projection(X, x) -> np.ndarray:
    X, x = np.asarray(X, np.float64), np.asarray(x, np.float64)
    if len(X) < 6:
        raise ValueError("the DLT needs at least 6 points")
    if is_coplanar(X):
        raise ValueError("coplanar points: the 11-parameter DLT is degenerate (use a homography)")
    T3, T2 = _normaliser(X), _normaliser(x)
    Xn = _h(X) @ T3.T
    xn = _h(x) @ T2.T
    xn = xn[:, :2] / xn[:, 2:3]
    rows = []
    for Xi, (u, v) in zip(Xn, xn, strict=True):
        rows.append(np.concatenate([Xi, np.zeros(4), -u * Xi]))
        rows.append(np.concatenate([np.zeros(4), Xi, -v * Xi]))
    _, _, Vt = np.linalg.svd(np.asarray(rows))
    Pn = Vt[-1].reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    return P / P[2, 3]


def estimate_homography(Xp, x) -> np.ndarray:
    Xp, x = np.asarray(Xp, np.float64), np.asarray(x, np.float64)
    if len(Xp) < 4:
        raise ValueError("a homography needs at least 4 points")
    T1, T2 = _normaliser(Xp), _normaliser(x)
    a = _h(Xp) @ T1.T
    b = _h(x) @ T2.T
    b = b[:, :2] / b[:, 2:3]
    rows = []
    for ai, (u, v) in zip(a, b, strict=True):
        rows.append(np.concatenate([ai, np.zeros(3), -u * ai]))
        rows.append(np.concatenate([np.zeros(3), ai, -v * ai]))
    _, _, Vt = np.linalg.svd(np.asarray(rows))
    H = np.linalg.inv(T2) @ Vt[-1].reshape(3, 3) @ T1
    return H / H[2, 2]


def reprojection_error(M, X, x) -> np.ndarray:
    """Pixel distances between x and M·X (M: 3×4 with X (n, 3), or 3×3 with X (n, 2))."""
    p = _h(np.asarray(X, np.float64)) @ np.asarray(M).T
    return np.linalg.norm(p[:, :2] / p[:, 2:3] - np.asarray(x), axis=1)
