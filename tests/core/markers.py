"""Helpers for marker-based geometry tests: emissive fronto-parallel disks and blob moments."""

from __future__ import annotations

import numpy as np

from lenssim import scene as scene_mod


def disk_objects(centres_world, radii, camera_rotation, radiance=1.0):
    """Emissive disks whose planes are parallel to the image plane, facing the camera.

    Mitsuba's disk has its normal on local +z; rotating it by Rᵀ·diag(1, -1, -1) puts its
    plane parallel to the image plane with the normal towards the camera.
    """
    objs = []
    flip = np.diag([1.0, -1.0, -1.0])
    rot = camera_rotation.T @ flip
    # rotation_deg is x-then-y-then-z Euler; recover the angles of `rot`.
    angles = euler_from_matrix(rot)
    for c, r in zip(centres_world, radii, strict=True):
        objs.append(
            {
                "type": "disk",
                "position": [float(v) for v in c],
                "scale": float(r),
                "rotation_deg": [float(a) for a in angles],
                "material": {"type": "diffuse", "reflectance": 0.0},
                "emitter": {"radiance": radiance},
            }
        )
    return objs


def euler_from_matrix(m):
    """Angles (deg) ax, ay, az with m = Rz·Ry·Rx."""
    sy = -m[2, 0]
    ay = np.arcsin(np.clip(sy, -1, 1))
    if abs(np.cos(ay)) > 1e-9:
        ax = np.arctan2(m[2, 1], m[2, 2])
        az = np.arctan2(m[1, 0], m[0, 0])
    else:  # gimbal lock
        ax = np.arctan2(-m[1, 2], m[1, 1])
        az = 0.0
    return np.degrees([ax, ay, az])


def make_scene(camera: dict, objects, spp=16, seed=0, extra=None):
    raw = {"render": {"spp": spp, "seed": seed, "max_depth": 2}, "camera": camera, "objects": objects}
    raw.update(extra or {})
    return scene_mod.from_dict(raw, source="<test>")


def blob_moments(image, centre_guess, half_window):
    """Intensity centroid (u, v) and per-axis variances in a window around a guess."""
    img = image.mean(axis=2) if image.ndim == 3 else image
    u0, v0 = int(round(centre_guess[0])), int(round(centre_guess[1]))
    h = int(np.ceil(half_window))
    ys, xs = slice(max(v0 - h, 0), v0 + h + 1), slice(max(u0 - h, 0), u0 + h + 1)
    patch = img[ys, xs].astype(np.float64)
    vv, uu = np.mgrid[ys, xs]
    total = patch.sum()
    if total <= 0:
        return np.array([np.nan, np.nan]), np.array([np.nan, np.nan]), 0.0
    cu = (patch * uu).sum() / total
    cv = (patch * vv).sum() / total
    var_u = (patch * (uu - cu) ** 2).sum() / total
    var_v = (patch * (vv - cv) ** 2).sum() / total
    return np.array([cu, cv]), np.array([var_u, var_v]), total


def grid_pixels(width, height, nx, ny, margin):
    us = np.linspace(margin, width - 1 - margin, nx)
    vs = np.linspace(margin, height - 1 - margin, ny)
    return np.array([(u, v) for v in vs for u in us])
