"""Chief rays: the real ray from an object point through the centre of the aperture stop.

The chief ray decides where a lens system images a point (its spot spreads around it; see
:mod:`lenssim.lenssystem.spot`). It is found per point and wavelength by Newton's method on the
ray's *aim point* (a, b) on the entrance-pupil plane z = ``entrance_pupil_z_mm``: the ray from
the object point towards (a, b, z_EP) is traced through the surfaces in front of the stop and
the stop surface itself, with the clear semi-diameters lifted (only the geometry counts while
solving), and the residual is its hit (x, y) on the stop, to be (0, 0):

1. start: 81 rays in the point's meridional plane, crossing the front vertex plane z = 0 at
   −2 … +2 front semi-diameters (a steep ray can cross that plane outside the rim and still
   meet a curved front surface inside it); the pair whose radial stop heights change sign, the one with
   the smaller residual, gives the linearly interpolated start (real pupils move off the
   paraxial centre at wide fields, so the paraxial guess a = b = 0 can miss the lens);
2. 2-D Newton with a forward-difference Jacobian (step 10⁻⁶ mm), a step halved (up to 10
   times) while it does not lower |residual|, until |residual| < :data:`TOLERANCE_MM`;
3. the converged ray is traced through the whole lens with its semi-diameters and the
   stopped-down stop, then to the sensor plane z = ``sensor_z_mm``.

Points at infinity are given as directions (the ray's direction fixed, its origin moved).

NaN marks what has no chief ray: object points not in front of the first vertex (z ≥ 0 in the
lens frame; behind the camera), a Newton that does not converge (no ray through the stop's
centre reaches the point), or a chief ray blocked by a semi-diameter or totally reflected.

The lens is duck-typed: anything with ``prescription``, ``entrance_pupil_z_mm``,
``sensor_z_mm``, ``stop_radius_mm``, ``blades`` and ``rotation_rad``
(:class:`lenssim.lenssystem.camera.LensSystemCamera`, or
:class:`lenssim.lenssystem.camera.LensState` rebuilt from a truth). Units: mm, nm; lens frame
(:mod:`lenssim.lenssystem`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.lens.xp import NP
from lenssim.lenssystem.trace import sag, trace, trace_numpy, trace_surfaces, unit

#: A chief ray counts as found when its stop hit lies this close to the stop's centre (mm).
TOLERANCE_MM = 1e-11
#: Newton iterations at most; forward-difference step (mm); rays of the starting scan.
MAX_ITERATIONS = 30
FD_STEP_MM = 1e-6
SCAN_RAYS = 81


@dataclasses.dataclass(frozen=True)
class ChiefRays:
    """Chief rays of N object points at one wavelength (NaN rows where there is none).

    aim_mm: (N, 2) where the object-space ray crosses the entrance-pupil plane.
    origin_mm, direction: (N, 3) the object-space ray (origin: its point on the plane 1 mm in
        front of the lens, :func:`start_z_mm`; the object point lies on its line; direction a
        unit vector).
    stop_residual_mm: (N,) the ray's distance from the stop's centre at the stop.
    sensor_mm: (N, 2) the hit (x, y) on the sensor plane. valid: (N,) bool.
    """

    aim_mm: np.ndarray
    origin_mm: np.ndarray
    direction: np.ndarray
    stop_residual_mm: np.ndarray
    sensor_mm: np.ndarray
    valid: np.ndarray


def start_z_mm(prescription) -> float:
    """z of a plane in front of the whole lens (mm): 1 mm before the foremost point of the first
    surface within its semi-diameter, and before z = 0."""
    s = prescription.surfaces[0]
    rim = trace_surfaces(prescription)[0]

    rim_sag = float(sag(NP, np.asarray(s.semi_diameter_mm**2), rim))
    return min(0.0, rim_sag) - 1.0


def _front_group(prescription):
    """The trace surfaces up to and including the stop, semi-diameters lifted, and their indices."""
    stop = prescription.stop_index
    surfaces = [dataclasses.replace(s, semi_diameter_mm=math.inf) for s in trace_surfaces(prescription)[: stop + 1]]
    return surfaces, stop


def object_rays(aim, ep_z, points=None, directions=None, z_start=-1.0):
    """(origin, direction) (N, 3) of the object-space rays aimed at ``aim`` (N, 2) on the plane
    z = ``ep_z``: from ``points`` (N, 3), or along ``directions`` (N, 3; +z towards the lens);
    the origin is where the ray crosses the plane z = ``z_start`` just in front of the lens
    (for a point: on its line, so a far point's trace does not lose its precision over a long t)."""
    aim3 = np.column_stack([aim[:, 0], aim[:, 1], np.full(len(aim), ep_z)])
    if points is not None:
        d = aim3 - points
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
    else:
        d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        origin = aim3 - d * ((ep_z - z_start) / d[:, 2])[:, None]
    return origin, d


def _stop_hits(surfaces, indices, origin, direction):
    """(x, y) (N, 2) of the rays on the stop surface, NaN where a surface is missed or TIR."""
    d = unit(NP, (direction[:, 0], direction[:, 1], direction[:, 2]))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        (px, py, _), _, alive = trace(
            NP,
            surfaces,
            (origin[:, 0], origin[:, 1], origin[:, 2]),
            d,
            indices,
            False,
            math.inf,
            0,
            0.0,
            np.ones(len(origin), bool),
        )
    out = np.column_stack([px, py])
    out[~(alive & np.isfinite(px) & np.isfinite(py))] = np.nan
    return out


def _residual_fn(prescription, wavelength_nm, ep_z, points, directions, z_start):
    surfaces, stop = _front_group(prescription)
    indices = prescription.indices(wavelength_nm)[: stop + 2]

    def residual(aim, rows):
        o, d = object_rays(
            aim,
            ep_z,
            None if points is None else points[rows],
            None if directions is None else directions[rows],
            z_start,
        )
        return _stop_hits(surfaces, indices, o, d)

    return residual


def _meridian(xy):
    """Unit vectors (N, 2) along the meridional direction of (x, y) (the +x axis on the axis)."""
    r = np.hypot(xy[:, 0], xy[:, 1])
    safe = np.where(r > 0, r, 1.0)
    return np.where((r > 0)[:, None], xy / safe[:, None], np.array([1.0, 0.0]))


def _start(residual, n, ep_z, points, directions, semi_mm):
    """Starting aims (N, 2) from the meridional scan (module docstring, step 1); NaN where no
    scan ray pair brackets the stop's centre."""
    base = points[:, :2] if points is not None else directions[:, :2]
    m = _meridian(base)
    q = np.linspace(-2.0 * semi_mm, 2.0 * semi_mm, SCAN_RAYS)
    rows = np.repeat(np.arange(n), SCAN_RAYS)
    cross = q[None, :, None] * m[:, None, :]  # (N, S, 2) points on the plane z = 0
    if points is not None:
        p = points[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = (ep_z - p[..., 2]) / (0.0 - p[..., 2])
        aim = p[..., :2] + (cross - p[..., :2]) * scale[..., None]
    else:
        d = directions[:, None, :]
        aim = cross + d[..., :2] / d[..., 2:3] * ep_z
    hits = residual(aim.reshape(-1, 2), rows).reshape(n, SCAN_RAYS, 2)
    radial = np.einsum("nsk,nk->ns", hits, m)
    size = np.hypot(hits[..., 0], hits[..., 1])
    a, b = radial[:, :-1], radial[:, 1:]
    with np.errstate(invalid="ignore"):
        bracket = (a * b <= 0) & np.isfinite(a) & np.isfinite(b)
    score = np.where(bracket, np.fmin(size[:, :-1], size[:, 1:]), np.inf)
    k = np.argmin(score, axis=1)
    i = np.arange(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.clip(a[i, k] / (a[i, k] - b[i, k]), 0.0, 1.0)
    w = np.where(np.isfinite(w), w, 0.5)
    start = aim[i, k] + w[:, None] * (aim[i, k + 1] - aim[i, k])
    start[~np.isfinite(score[i, k])] = np.nan
    return start


def solve_aims(prescription, wavelength_nm, ep_z, points=None, directions=None):
    """(aim (N, 2), stop residual (N,)): the entrance-pupil aim points of the chief rays of
    ``points`` (N, 3, lens frame, mm) or of ``directions`` (N, 3) at infinity (module
    docstring, steps 1–2); NaN aims where the solve fails."""
    if (points is None) == (directions is None):
        raise ValueError("give points or directions")
    src = np.asarray(points if points is not None else directions, np.float64).reshape(-1, 3)
    points = src if points is not None else None
    directions = src if directions is not None else None
    n = len(src)
    z_start = start_z_mm(prescription)
    usable = np.isfinite(src).all(axis=1)
    if points is not None:
        usable &= src[:, 2] < z_start + 1.0 - 1e-9  # in front of the first vertex (and its rim)
    else:
        usable &= src[:, 2] > 0
    aim = np.full((n, 2), np.nan)
    res = np.full(n, np.nan)
    rows = np.flatnonzero(usable)
    if not len(rows):
        return aim, res
    semi = prescription.surfaces[0].semi_diameter_mm
    sub_points = None if points is None else points[rows]
    sub_dirs = None if directions is None else directions[rows]
    local = _residual_fn(prescription, wavelength_nm, ep_z, sub_points, sub_dirs, z_start)
    x = _start(local, len(rows), ep_z, sub_points, sub_dirs, semi)
    f = local(x, np.arange(len(rows)))
    norm = np.hypot(f[:, 0], f[:, 1])
    active = np.isfinite(norm) & (norm >= TOLERANCE_MM)
    for _ in range(MAX_ITERATIONS):
        act = np.flatnonzero(active)
        if not len(act):
            break
        xa, fa = x[act], f[act]
        fx = local(xa + [FD_STEP_MM, 0.0], act)
        fy = local(xa + [0.0, FD_STEP_MM], act)
        J = np.stack([(fx - fa) / FD_STEP_MM, (fy - fa) / FD_STEP_MM], axis=2)  # J[:, i, j] = dF_i/da_j
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            step = (
                -np.column_stack(
                    [J[:, 1, 1] * fa[:, 0] - J[:, 0, 1] * fa[:, 1], -J[:, 1, 0] * fa[:, 0] + J[:, 0, 0] * fa[:, 1]]
                )
                / det[:, None]
            )
        bad = ~np.isfinite(step).all(axis=1)
        step[bad] = 0.0
        old = norm[act]
        scale = np.ones(len(act))
        new_x, new_f, new_n = xa.copy(), fa.copy(), old.copy()
        todo = ~bad
        for _ in range(10):
            idx = np.flatnonzero(todo)
            if not len(idx):
                break
            trial = xa[idx] + step[idx] * scale[idx, None]
            ft = local(trial, act[idx])
            nt = np.hypot(ft[:, 0], ft[:, 1])
            better = np.isfinite(nt) & (nt < old[idx])
            good = idx[better]
            new_x[good], new_f[good], new_n[good] = trial[better], ft[better], nt[better]
            todo[good] = False
            scale[todo] *= 0.5
        stuck = todo | bad
        x[act], f[act], norm[act] = new_x, new_f, new_n
        active[act[stuck]] = False
        active[act] &= norm[act] >= TOLERANCE_MM
    converged = np.isfinite(norm) & (norm < TOLERANCE_MM)
    aim[rows[converged]] = x[converged]
    res[rows] = norm
    return aim, res


def chief_rays(lens, wavelength_nm: float, points_mm=None, directions=None) -> ChiefRays:
    """Chief rays of ``points_mm`` (N, 3; lens frame, mm) or of ``directions`` (N, 3; points at
    infinity, +z towards the lens) at ``wavelength_nm``, traced to ``lens.sensor_z_mm``."""
    prescription = lens.prescription
    src = np.asarray(points_mm if points_mm is not None else directions, np.float64).reshape(-1, 3)
    aim, res = solve_aims(
        prescription,
        wavelength_nm,
        lens.entrance_pupil_z_mm,
        src if points_mm is not None else None,
        src if directions is not None else None,
    )
    n = len(src)
    origin, direction = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    sensor = np.full((n, 2), np.nan)
    ok = np.isfinite(aim).all(axis=1)
    rows = np.flatnonzero(ok)
    if len(rows):
        o, d = object_rays(
            aim[rows],
            lens.entrance_pupil_z_mm,
            src[rows] if points_mm is not None else None,
            src[rows] if directions is not None else None,
            start_z_mm(prescription),
        )
        origin[rows], direction[rows] = o, d
        hit = to_sensor(lens, wavelength_nm, o, d)
        sensor[rows] = hit
        ok[rows] = np.isfinite(hit).all(axis=1)
    sensor[~ok] = np.nan
    return ChiefRays(aim, origin, direction, res, sensor, ok)


def to_sensor(lens, wavelength_nm: float, origins, directions) -> np.ndarray:
    """(x, y) (N, 2) where object-space rays meet the sensor plane, through the lens with its
    semi-diameters and the stopped-down stop; NaN for rays that do not pass."""
    p, d, alive = trace_numpy(
        lens.prescription,
        wavelength_nm,
        origins,
        directions,
        stop_radius=lens.stop_radius_mm,
        blades=lens.blades,
        rotation_rad=lens.rotation_rad,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (lens.sensor_z_mm - p[:, 2]) / d[:, 2]
        xy = p[:, :2] + d[:, :2] * t[:, None]
    xy[~(alive & (d[:, 2] > 0))] = np.nan
    return xy


def sensor_to_pixel(sensor_mm, principal_point, pitch_m) -> np.ndarray:
    """Pixels (N, 2) of sensor points (x, y) (mm): the image is inverted
    (:mod:`lenssim.lenssystem.camera`): u = cx − x / pitch_x, v = cy − y / pitch_y."""
    xy = np.asarray(sensor_mm, np.float64).reshape(-1, 2)
    cx, cy = principal_point
    return np.column_stack([cx - xy[:, 0] / (pitch_m[0] * 1e3), cy - xy[:, 1] / (pitch_m[1] * 1e3)])


def pixel_to_sensor(uv, principal_point, pitch_m) -> np.ndarray:
    """The inverse of :func:`sensor_to_pixel` (mm)."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    cx, cy = principal_point
    return np.column_stack([-(uv[:, 0] - cx) * pitch_m[0] * 1e3, -(uv[:, 1] - cy) * pitch_m[1] * 1e3])
