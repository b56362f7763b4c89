"""Spot centroids: where the light of an object point lands on the sensor, on average.

For each point, rays from it are aimed at a square grid of points on the entrance-pupil plane
z = ``entrance_pupil_z_mm``, traced through the lens (semi-diameters, the stopped-down stop with
its blades) to the sensor plane; the centroid is the weighted mean of the hits of the rays
that pass. Every grid ray stands for an equal area of the entrance-pupil plane; its weight is
the solid angle that area subtends at the point, |Δz|·dA / d³ (d the point–grid distance,
Δz its axial part), so the centroid is that of an isotropic point source's flux — what a
rendered point's image averages to. For a point at infinity (a direction) every ray weighs the
same (the beam is uniform over the pupil plane).

The grid is placed in two passes, after pbrt-v4's exit-pupil bounds (Pharr et al., *PBR* 4th
ed., §5.3.3): a coarse 17 × 17 grid over a square of half-width 1.5 entrance-pupil radii about
the chief ray's aim (the real pupil moves and changes shape off the axis), doubled (at most
three times) while rays on its border still pass; then a ``grid`` × ``grid`` grid over the box
of the coarse rays that passed, grown by one coarse cell, whose cells on the edge of the
passing region (a 4-neighbour differs) are each traced again with 4 × 4 rays of 1/16 the
weight (the edge decides the centroid's error: 32 cells without this were 0.035 px off a
dense trace for a 20-px spot, see tests/lenssystem/test_chief_fit.py). Vignetting by the semi-diameters
(the cat's eye) therefore shapes the spot. NaN where no ray passes or there is no chief ray.
About 3000 rays per point (5 ms per point and wavelength in numpy float64); against ~10⁶ rays
the centroid is within 0.003 px for 20-px spots.

Units: mm, nm; lens frame (:mod:`lenssim.lenssystem`). ``lens`` as in
:mod:`lenssim.lenssystem.chief` plus ``efl_mm`` and ``f_number`` (the entrance pupil's radius
EFL / 2N).
"""

from __future__ import annotations

import numpy as np

from lenssim.lenssystem.chief import chief_rays, object_rays, start_z_mm, to_sensor

#: Rays per side of the coarse and (default) fine pupil grids; the coarse square's half-width in
#: entrance-pupil radii; how often it may double.
COARSE = 17
GRID = 32
REFINE = 4
HALF_WIDTH_EP = 1.5
DOUBLINGS = 3


def _unit_grid(n: int) -> np.ndarray:
    """(n², 2) cell centres of a grid over [−1, 1]² (n odd: the centre is one of them)."""
    c = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    gx, gy = np.meshgrid(c, c, indexing="xy")
    return np.column_stack([gx.ravel(), gy.ravel()])


def _trace_aims(lens, wavelength_nm, aim, rows, points, directions):
    """Sensor hits (M, 2) and solid-angle weights (M,) (0 where the ray does not pass) of rays
    from point ``rows`` (M,) towards ``aim`` (M, 2) on the entrance-pupil plane."""
    z_start = start_z_mm(lens.prescription)
    o, d = object_rays(
        aim,
        lens.entrance_pupil_z_mm,
        None if points is None else points[rows],
        None if directions is None else directions[rows],
        z_start,
    )
    hits = to_sensor(lens, wavelength_nm, o, d)
    if points is None:
        weight = np.ones(len(aim))
    else:
        delta = np.column_stack([aim, np.full(len(aim), lens.entrance_pupil_z_mm)]) - points[rows]
        dist = np.linalg.norm(delta, axis=1)
        weight = np.abs(delta[:, 2]) / dist**3
    return hits, np.where(np.isfinite(hits).all(axis=1), weight, 0.0)


def _trace_grid(lens, wavelength_nm, centre, half, unit, points, directions):
    """Sensor hits (N, M, 2) and ray weights (N, M) of the grid ``centre + half·unit`` on the
    entrance-pupil plane, per point (centre (N, 2), half (N, 2))."""
    n, m = len(centre), len(unit)
    aim = (centre[:, None, :] + half[:, None, :] * unit[None, :, :]).reshape(-1, 2)
    hits, weight = _trace_aims(lens, wavelength_nm, aim, np.repeat(np.arange(n), m), points, directions)
    return hits.reshape(n, m, 2), weight.reshape(n, m)


def _boundary(alive):
    """(N, g, g) → cells whose pass/block state differs from a 4-neighbour's (outside: blocked)."""
    padded = np.pad(alive, ((0, 0), (1, 1), (1, 1)), constant_values=False)
    centre = padded[:, 1:-1, 1:-1]
    return (
        (centre != padded[:, :-2, 1:-1])
        | (centre != padded[:, 2:, 1:-1])
        | (centre != padded[:, 1:-1, :-2])
        | (centre != padded[:, 1:-1, 2:])
    )


def spot_centroids(lens, wavelength_nm: float, points_mm=None, directions=None, grid: int = GRID, chief=None):
    """(centroid (N, 2) on the sensor plane, mm; rays passed (N,)) of ``points_mm`` (N, 3, lens
    frame) or ``directions`` (points at infinity) at ``wavelength_nm``; ``chief``: their
    :class:`~lenssim.lenssystem.chief.ChiefRays` when already traced."""
    src = np.asarray(points_mm if points_mm is not None else directions, np.float64).reshape(-1, 3)
    pts = src if points_mm is not None else None
    dirs = src if directions is not None else None
    if chief is None:
        chief = chief_rays(lens, wavelength_nm, pts, dirs)
    n = len(src)
    centroid = np.full((n, 2), np.nan)
    passed = np.zeros(n, np.int64)
    rows = np.flatnonzero(chief.valid)
    if not len(rows):
        return centroid, passed
    p = None if pts is None else pts[rows]
    d = None if dirs is None else dirs[rows]
    ep_radius = lens.efl_mm / (2.0 * lens.f_number)
    centre = chief.aim_mm[rows].copy()
    half = np.full((len(rows), 2), HALF_WIDTH_EP * ep_radius)
    coarse = _unit_grid(COARSE)
    border = (np.abs(coarse) > 1.0 - 1.5 / COARSE).any(axis=1)
    for attempt in range(DOUBLINGS + 1):
        _, w = _trace_grid(lens, wavelength_nm, centre, half, coarse, p, d)
        alive = w > 0
        grow = (alive & border[None, :]).any(axis=1)
        if attempt == DOUBLINGS or not grow.any():
            break
        half[grow] *= 2.0
    # the box of the coarse rays that passed, grown by one coarse cell
    cell = 2.0 * half / COARSE
    pos = centre[:, None, :] + half[:, None, :] * coarse[None, :, :]
    big = np.where(alive[..., None], pos, np.nan)
    with np.errstate(invalid="ignore"):
        lo = np.nanmin(big, axis=1) - cell
        hi = np.nanmax(big, axis=1) + cell
    some = alive.any(axis=1)
    lo[~some], hi[~some] = centre[~some] - cell[~some], centre[~some] + cell[~some]
    g = int(grid)
    box_centre, box_half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    hits, w = _trace_grid(lens, wavelength_nm, box_centre, box_half, _unit_grid(g), p, d)
    # the cells the pupil's edge crosses: their one ray replaced by REFINE² rays
    edge = _boundary((w > 0).reshape(-1, g, g)).reshape(len(rows), -1)
    k, cell_index = np.nonzero(edge)
    sub = _unit_grid(REFINE) / g  # offsets inside a cell, in units of the box half-width
    cell_centre = box_centre[k] + box_half[k] * _unit_grid(g)[cell_index]
    aims = (cell_centre[:, None, :] + box_half[k][:, None, :] * sub[None, :, :]).reshape(-1, 2)
    sub_rows = np.repeat(k, len(sub))
    sub_hits, sub_w = _trace_aims(lens, wavelength_nm, aims, sub_rows, p, d)
    sub_w = sub_w / len(sub)
    w = np.where(edge, 0.0, w)
    total = w.sum(axis=1) + np.bincount(sub_rows, sub_w, minlength=len(rows))
    moment = np.einsum("nm,nmk->nk", w, np.nan_to_num(hits))
    for axis in range(2):
        moment[:, axis] += np.bincount(sub_rows, sub_w * np.nan_to_num(sub_hits[:, axis]), minlength=len(rows))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = moment / total[:, None]
    c[total <= 0] = np.nan
    centroid[rows] = c
    passed[rows] = (w > 0).sum(axis=1) + np.bincount(sub_rows, sub_w > 0, minlength=len(rows))
    return centroid, passed
