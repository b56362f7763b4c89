"""Seeded view sampling, like a careful human's calibration session.

Each view aims the board's centre at a point of the image (a shuffled, jittered grid of aim
points, so that over the session the board visits every region, corners included), at a
distance drawn from a range, tilted about the board's x and y axes by up to ``max_tilt_deg``
(stratified: every view draws from its own slice of the tilt range, in shuffled order) and
rolled by up to ``max_roll_deg``. A view is accepted when every point is inside the image with
``margin_px`` to spare and the whole sheet (its white border) with ``margin_px / 4`` (after the
full lens model, in every rig camera); otherwise the aim point
is pulled towards the image centre step by step, so boards aimed at a corner end up touching it.
A chosen ``partial_fraction`` of views instead aims past the image border and keeps views in
which 30–90 % of the points are visible.

Poses are target → camera (OpenCV): X_cam = R·X_target + t. The camera moves; the target stays
at the world origin (target frame = world frame).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from lenssim.base.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class PoseOptions:
    """views: number of views (>= 1). seed: RNG seed. max_tilt_deg: tilt bound about the
    board's x and y axes (0..80, default 45). max_roll_deg: in-plane rotation bound (default 20).
    distance_m: (near, far) camera distance to the board centre, metres; None: the board's width
    spans 80 % .. 35 % of the image width. margin_px: free pixels around the points (default 20).
    partial_fraction: share of views with the board partly outside (0..1, default 0)."""

    views: int = 20
    seed: int = 0
    max_tilt_deg: float = 45.0
    max_roll_deg: float = 20.0
    distance_m: tuple | None = None
    margin_px: float = 20.0
    partial_fraction: float = 0.0
    coverage_cells: tuple = (8, 6)

    def __post_init__(self):
        if self.views < 1:
            raise ConfigError(None, "--views", f"must be >= 1 (got {self.views})")
        if not 0 <= self.max_tilt_deg <= 80:
            raise ConfigError(None, "--max-tilt-deg", f"must be in 0..80 degrees (got {self.max_tilt_deg:g})")
        if not 0 <= self.partial_fraction <= 1:
            raise ConfigError(None, "--partial", f"must be in 0..1 (got {self.partial_fraction:g})")
        if self.distance_m is not None and not (0 < self.distance_m[0] <= self.distance_m[1]):
            raise ConfigError(None, "--distance-m", f"need 0 < near <= far (got {self.distance_m})")


#: The narrowest a board may appear at the nearest distance of the range, pixels.
MIN_BOARD_PX = 16


def default_distances(target, K, width) -> tuple[float, float]:
    x0, _, x1, _ = target.extent()
    w = x1 - x0
    fx = float(K[0, 0])
    return fx * w / (0.8 * width), fx * w / (0.35 * width)


def visible(uv, pts_cam, normals_cam, width, height, margin=0.0) -> np.ndarray:
    """Per point: in front of the camera, facing it, and inside the image with ``margin``
    (pixel centres, OpenCV: the image spans [-0.5, W-0.5] × [-0.5, H-0.5])."""
    inside = (
        (uv[:, 0] >= margin - 0.5)
        & (uv[:, 0] <= width - 0.5 - margin)
        & (uv[:, 1] >= margin - 0.5)
        & (uv[:, 1] <= height - 0.5 - margin)
    )
    front = pts_cam[:, 2] > 1e-6
    facing = np.einsum("ij,ij->i", normals_cam, -pts_cam) > 0
    return inside & front & facing & np.isfinite(uv).all(axis=1)


def sample_poses(target, cameras, project, opts: PoseOptions) -> list[dict]:
    """Sample ``opts.views`` target → camera poses (of rig camera 0).

    cameras: list of (Camera, R_rel, T_rel) — each rig camera and its pose relative to camera
        0 (X_j = R_rel·X_0 + T_rel); a single camera is [(camera, I, 0)].
    project: project(camera_index, points_cam (N, 3)) -> (N, 2) pixels through the lens.
    Returns [{"R", "t", "partial", "aim_px", "distance_m", "tilt_deg", "tries"}].
    """
    rng = np.random.default_rng(opts.seed)
    cam0 = cameras[0][0]
    W, H = cam0.width, cam0.height
    K = cam0.K
    obj = target.object_points()
    flat = target.flat_points()
    normals = target.surface_normal(flat[:, 0], flat[:, 1])
    outline = target.outline_points()
    centre = np.array([0.5 * (flat[:, 0].min() + flat[:, 0].max()), 0.5 * (flat[:, 1].min() + flat[:, 1].max()), 0.0])
    near, far = opts.distance_m or default_distances(target, K, W)
    x0, _, x1, _ = target.extent()
    board_px = float(K[0, 0]) * (x1 - x0) / near  # the board's width in pixels at the nearest distance
    if not board_px >= MIN_BOARD_PX:  # every view would show an unreadable speck (found: distance 1e6 m)
        raise ConfigError(
            None,
            "--distance-m",
            f"at the nearest distance, {near:g} m, the board is {board_px:.3g} px "
            f"wide: at least {MIN_BOARD_PX} px are needed to see its pattern "
            "(bring the distance range closer)",
        )
    n = opts.views
    n_partial = int(round(opts.partial_fraction * n))
    partial_flags = np.zeros(n, bool)
    partial_flags[rng.permutation(n)[:n_partial]] = True
    # aim points: a jittered grid over the image, shuffled
    gx = max(1, int(math.ceil(math.sqrt(n * W / H))))
    gy = max(1, int(math.ceil(n / gx)))
    cells = [(i, j) for j in range(gy) for i in range(gx)]
    order = rng.permutation(len(cells))
    # stratified tilts: per view one slice of [-max, max] for each axis, shuffled independently
    tmax = math.radians(opts.max_tilt_deg)
    tilt_x = -tmax + 2 * tmax * (rng.permutation(n) + rng.random(n)) / n
    tilt_y = -tmax + 2 * tmax * (rng.permutation(n) + rng.random(n)) / n
    dists = near + (far - near) * (rng.permutation(n) + rng.random(n)) / n
    out = []
    Kinv = np.linalg.inv(K)
    for v in range(n):
        ci, cj = cells[order[v % len(cells)]]
        tries = 0
        accepted = None
        for attempt in range(100):
            if attempt % 20 == 0 and attempt:
                # re-draw the view's tilt/roll/distance when pulling in did not help
                tilt_x[v] = rng.uniform(-tmax, tmax) * 0.8 ** (attempt // 20)
                tilt_y[v] = rng.uniform(-tmax, tmax) * 0.8 ** (attempt // 20)
                dists[v] = rng.uniform(near, far) * (1 + 0.1 * (attempt // 20))
            if attempt % 20 == 0:
                au = (ci + rng.random()) / gx
                av = (cj + rng.random()) / gy
                # aim beyond the frame: pulled in step by step, the board ends up touching the
                # edge (partial views: the border is crossed, nothing is pulled in)
                stretch = 1.4 if partial_flags[v] else 1.3
                au, av = 0.5 + stretch * (au - 0.5), 0.5 + stretch * (av - 0.5)
                roll = math.radians(rng.uniform(-opts.max_roll_deg, opts.max_roll_deg))
            pull = 0.0 if partial_flags[v] else 0.05 * (attempt % 20)
            aim = np.array([(0.5 + (au - 0.5) * (1 - pull)) * W - 0.5, (0.5 + (av - 0.5) * (1 - pull)) * H - 0.5])
            R = Rotation.from_euler("xyz", [tilt_x[v], tilt_y[v], roll]).as_matrix()  # Rz·Ry·Rx
            ray = Kinv @ np.array([aim[0], aim[1], 1.0])
            ray /= np.linalg.norm(ray)
            t = dists[v] * ray - R @ centre
            tries += 1
            fractions = []
            ok = True
            for j, (cam, R_rel, T_rel) in enumerate(cameras):
                Rj, tj = R_rel @ R, R_rel @ t + T_rel
                pc = obj @ Rj.T + tj
                if np.any(pc[:, 2] <= 0.05 * near):
                    ok = False
                    break
                uv = project(j, pc)
                vis = visible(
                    uv, pc, normals @ Rj.T, cam.width, cam.height, margin=0.0 if partial_flags[v] else opts.margin_px
                )
                if not partial_flags[v]:  # the whole sheet (white border included) inside
                    po = outline @ Rj.T + tj
                    if np.any(po[:, 2] <= 0):
                        ok = False
                        break
                    uvo = project(j, po)
                    m = opts.margin_px * 0.25
                    if not np.all(
                        (uvo[:, 0] >= m - 0.5)
                        & (uvo[:, 0] <= cam.width - 0.5 - m)
                        & (uvo[:, 1] >= m - 0.5)
                        & (uvo[:, 1] <= cam.height - 0.5 - m)
                    ):
                        vis = vis & False
                fractions.append(vis.mean())
            if not ok:
                continue
            if partial_flags[v]:
                ok = all(0.3 <= f <= 0.9 for f in fractions)
            else:
                ok = all(f == 1.0 for f in fractions)
            if ok:
                accepted = (R, t, aim, roll)
                break
        if accepted is None:
            raise ConfigError(
                None,
                "--distance-m",
                f"view {v}: found no pose with the whole target inside the image "
                f"after {tries} tries; widen the distance range or lower "
                "--max-tilt-deg",
            )
        R, t, aim, roll = accepted
        out.append(
            {
                "R": R,
                "t": t,
                "partial": bool(partial_flags[v]),
                "aim_px": aim.tolist(),
                "distance_m": float(np.linalg.norm(R @ centre + t)),
                "tilt_deg": [math.degrees(tilt_x[v]), math.degrees(tilt_y[v])],
                "roll_deg": math.degrees(roll),
                "tries": tries,
            }
        )
    return out


def coverage_map(points_per_view, width, height, cells=(8, 6)) -> dict:
    """Count, per image cell, the visible points seen over all views.

    points_per_view: list of (N, 2) pixel arrays of visible points. Returns
    {"cells": [nx, ny], "counts": ny × nx list (row 0 = top), "covered_fraction": ...}."""
    nx, ny = cells
    counts = np.zeros((ny, nx), np.int64)
    for uv in points_per_view:
        if len(uv) == 0:
            continue
        i = np.clip(((uv[:, 0] + 0.5) / width * nx).astype(int), 0, nx - 1)
        j = np.clip(((uv[:, 1] + 0.5) / height * ny).astype(int), 0, ny - 1)
        np.add.at(counts, (j, i), 1)
    corner_cells = [counts[0, 0], counts[0, -1], counts[-1, 0], counts[-1, -1]]
    return {
        "cells": [nx, ny],
        "cell_size_px": [width / nx, height / ny],
        "counts": counts.tolist(),
        "covered_fraction": float((counts > 0).mean()),
        "corner_cells_covered": int(sum(c > 0 for c in corner_cells)),
        "definition": "visible target points per image cell over all views; row 0 is the image top",
    }
