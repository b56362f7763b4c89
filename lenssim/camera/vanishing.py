"""Vanishing points and vanishing lines (the horizon) of a camera: projective geometry of
directions and planes at infinity.

Frames and units: directions and normals in the world frame (any length, not zero); pixels
in OpenCV's convention (centre of pixel (0, 0) at (0, 0)). The projection is the ideal one,
``P = K·[R | t]``, before any lens distortion (a distorted image bends the lines themselves).

A world direction ``d`` is the point at infinity ``(d, 0)``; its image is
``v = P·(d, 0) = K·R·d`` (homogeneous). All lines parallel to ``d`` meet there. When the third
coordinate is 0 the direction is parallel to the image plane and the lines stay parallel in
the image: the vanishing point is itself at infinity.

A plane with normal ``n`` holds the directions ``d`` with ``n·d = 0``; their vanishing points
lie on the line ``l = (K·R)⁻ᵀ·n`` (so ``lᵀ·v = nᵀ·Rᵀ·K⁻¹·K·R·d = n·d = 0``): the plane's
vanishing line, the horizon for the ground. Reference: Hartley & Zisserman, *Multiple View
Geometry*, 2nd ed., §8.6 (vanishing points, result 8.20 and vanishing lines, result 8.16).

Affine cameras (orthographic, weak perspective) keep parallel lines parallel: every vanishing
point and the horizon are at infinity (homogeneous third coordinate 0; the line ``(0, 0, 1)``).

The equirectangular camera (:mod:`lenssim.camera.equirectangular`) sees every direction: the
lines parallel to ``d`` meet at two antipodal points, the pixels of ``R·d`` and ``−R·d``
(:func:`sphere_truth_block`), and a plane's vanishing line is its great circle of directions,
the pixels whose ray ``r`` (camera frame) has ``(R·n)·r = 0``: a sinusoid in latitude, not a line.
"""

from __future__ import annotations

import numpy as np

from lenssim.camera import equirectangular

#: |w| below this fraction of |v| counts as 0: the vanishing point is at infinity
AT_INFINITY_REL = 1e-12

WORLD_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def vanishing_point(camera_matrix, direction_world) -> tuple[np.ndarray, np.ndarray | None]:
    """Image of the world direction ``direction_world`` (3,) under the 3×3 ``camera_matrix``
    ``K·R`` (the left 3×3 block of P; for an affine camera that block, whose last row is 0).

    Returns (homogeneous (3,), pixel [u, v] or None when the point is at infinity).
    """
    v = np.asarray(camera_matrix, np.float64) @ np.asarray(direction_world, np.float64)
    if abs(v[2]) <= AT_INFINITY_REL * np.linalg.norm(v):
        return v, None
    return v, v[:2] / v[2]


def vanishing_line(camera_matrix, normal_world) -> np.ndarray:
    """Vanishing line ``l = (K·R)⁻ᵀ·n`` of the planes with world normal ``normal_world`` (3,),
    scaled so that ``l[0]² + l[1]² = 1`` (then ``l·(u, v, 1)`` is the signed distance in pixels
    from the line) unless the line is at infinity (the plane parallel to the image plane), when
    it is scaled to ``(0, 0, ±1)``."""
    line = np.linalg.solve(np.asarray(camera_matrix, np.float64).T, np.asarray(normal_world, np.float64))
    scale = np.hypot(line[0], line[1])
    if scale <= AT_INFINITY_REL * np.linalg.norm(line):
        return line / abs(line[2])
    return line / scale


def truth_block(P, is_affine: bool, directions=(), ground_normal=(0.0, 1.0, 0.0)) -> dict:
    """The truth's ``vanishing_points`` (the world axes, then ``directions``) and ``horizon``.

    ``P``: the camera's 3×4 projection (affine: last row 0 0 0 1). Each entry: ``name``,
    ``direction`` (as given), ``homogeneous`` (K·R·d) and ``pixel`` ([u, v] or None).
    """
    M = np.asarray(P, np.float64)[:, :3]
    named = [(axis, d) for axis, d in WORLD_AXES.items()]
    named += [(f"directions[{i}]", d) for i, d in enumerate(directions)]
    points = []
    for name, d in named:
        hom, pixel = vanishing_point(M, d)
        points.append(
            {
                "name": name,
                "direction": [float(x) for x in d],
                "homogeneous": hom.tolist(),
                "pixel": None if pixel is None else pixel.tolist(),
            }
        )
    if is_affine:
        line = np.array([0.0, 0.0, 1.0])
    else:
        line = vanishing_line(M, ground_normal)
    horizon = {
        "normal": [float(x) for x in ground_normal],
        "line": line.tolist(),
        "definition": "l = (K·R)^-T·n, scaled so l0² + l1² = 1: l·(u, v, 1) = 0 on the line, "
        "else the signed distance in px; (0, 0, 1): at infinity",
    }
    return {"vanishing_points": points, "horizon": horizon}


def sphere_truth_block(rotation, size, lon_range, lat_range, directions=(), ground_normal=(0.0, 1.0, 0.0)) -> dict:
    """:func:`truth_block` for the equirectangular camera (no K, no P): per direction its pixel
    (the image of ``R·d``) and its antipode's (``−R·d``), [u, v] or None outside the window; the
    horizon as the great circle of the plane's directions.

    ``rotation``: R, world → camera (3×3); ``size``: (W, H) px; ``lon_range``, ``lat_range``: the
    window (radians); ``directions``, ``ground_normal``: world frame, any length, not zero.
    """
    R = np.asarray(rotation, np.float64)
    named = [(axis, d) for axis, d in WORLD_AXES.items()]
    named += [(f"directions[{i}]", d) for i, d in enumerate(directions)]

    def pixel(ray) -> list | None:
        uv = equirectangular.pixels_from_rays(ray, size, lon_range, lat_range)[0]
        return None if not np.isfinite(uv).all() else uv.tolist()

    points = []
    for name, d in named:
        ray = R @ np.asarray(d, np.float64)
        ray = ray / np.linalg.norm(ray)
        points.append(
            {
                "name": name,
                "direction": [float(x) for x in d],
                "homogeneous": None,
                "camera_direction": ray.tolist(),
                "pixel": pixel(ray),
                "antipode_pixel": pixel(-ray),
            }
        )
    normal_camera = R @ np.asarray(ground_normal, np.float64)
    normal_camera = normal_camera / np.linalg.norm(normal_camera)
    horizon = {
        "normal": [float(x) for x in ground_normal],
        "line": None,
        "normal_camera": normal_camera.tolist(),
        "definition": "equirectangular: no line; the horizon is the great circle of directions r "
        "(camera frame) with normal_camera·r = 0, i.e. the pixels at longitude lon and latitude "
        "lat = atan((n_x·sin lon + n_z·cos lon)/n_y) (n = normal_camera; a vertical plane, n_y = 0: "
        "the two longitudes with n_x·sin lon + n_z·cos lon = 0, every latitude)",
    }
    return {"vanishing_points": points, "horizon": horizon}
