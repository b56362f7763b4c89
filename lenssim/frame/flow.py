"""Optical flow (``render.aovs = ["flow", …]``): where each pixel's surface point is in the previous
and the next frame, computed exactly from the scene, never estimated from the images.

The frames. A frame's neighbours are the same camera with its shutter opened one frame interval
Δ earlier (previous) or later (next): ``camera.shutter.open_ms`` ∓/± Δ on the scene's time axis,
so a ``[camera.motion]`` trajectory and moving objects (``velocity_m_s``, absolute time) are
followed to them, and each neighbour's rows take their own times as the frame's do. Δ is
``render.flow_interval_ms``; ``lenssim sequence`` sets it to 1/fps, and without it Δ is the
frame's window, readout + exposure (back-to-back frames: the shortest period a sequence allows).
A sequence frame also gets ``render.flow_frames_ms`` = [first, last] opening of the sequence, so
its first frame has no previous frame and its last no next. A neighbour also does not exist when
its window lies outside a trajectory's keyframes or file (without ``camera.motion.hold_ends``).

Each pixel. The surface point P is where the pixel centre's chief ray (through the lens model,
the same rays as every AOV: :mod:`lenssim.frame.aovs`) first meets the scene, taken in float64
as origin + t·direction of that ray (the renderer's ``ray_point`` plane, so P lies on the ray
exactly and projects back to the pixel centre to ~1e-12 px). Everything is where it is at the
pixel's time t (:func:`pixel_times`; global shutter: the frame's reference time; rolling: the
pixel's readout line's mid-exposure): a moving camera casts each pixel's ray from its pose then,
and the ray meets the moving objects where they are then. A moving object's point moves on with
its velocity, P' = P + v·(t' − t). P' is projected with the neighbour's camera through the full
lens model (``lenssim.project``'s mapping, green channel): p'. The flow is p' − p, p the pixel
centre (OpenCV pixels: x right, y down), in output pixels.

Moving objects at each ray's time. Under a global shutter every pixel's time is the reference
time: the renderer's scene is loaded with the objects there (:class:`objects_at`). Under a
rolling shutter each row has its own time and Mitsuba has no moving shapes, but the moving
objects only translate (``velocity_m_s``): a ray at time t meets an object of velocity v, placed
at X + v·(t − t_ref) then, where the ray shifted by −v·(t − t_ref) meets it placed at t_ref, at
the same distance along the ray. The renderer keeps the scene in parts
(:meth:`lenssim.rendering.renderer.Renderer.moving_parts`): the still shapes, and per distinct
velocity a Mitsuba scene of the objects moving so, placed at the frame's reference time t_ref;
each chief ray is traced in every part (a moving part's with its origin shifted by
−v·(t − t_ref), float64 then float32) and the nearest hit is kept, so P = origin + t·direction of
the unshifted ray, exactly on it, and its instance and velocity are the part's it hit (on the
device the velocity comes from that very trace; in numpy from the instance plane of the same
trace). Every chief-ray plane of such a frame comes from that trace (``position``: the hit where
the object is at the pixel's time), so the planes agree with the flow, and with the colour image
as far as its sub-frames do (each line sees the objects at the sub-frames in its own window:
:mod:`lenssim.motion.objects`). One trace per part, exact at any speed, where reloading the scene
at each row's time would cost a load and a trace per row.

Rolling shutter. The neighbour's pose, and where a moving object's point is, depend on the row p'
lands on, whose time depends on p': p' = proj(P + v·(t(p') − t), pose(t(p'))), with t(line) the
line's mid-exposure, lines continuous (the pose between two lines' times interpolated, as
``lenssim.project`` does; lines past the first and last clipped to them, for the pose and the
point's time alike). It is solved by fixed-point iteration from the projection of P moved to the
neighbour's reference time at its reference pose (a still camera with moving objects too); each
step moves the point to its line's time and the pose to its line and shrinks the error by the
image's speed across the lines (the camera's and the object's motion together) times the line
delay (lines moved per line read): a square moving across the lines at a px/s under a line delay
δ lands Δy = a·Δ/(1 − a·δ) away, the limit of the steps. It converges when a·δ is below 1, which
any motion slower than the readout sweep satisfies;
each point steps until a step moves it by less than :data:`ROLLING_TOLERANCE_PX` (or its
projection is NaN), at most :data:`ROLLING_ITERATIONS` steps. The steps taken (the most any point
took) and the last step's largest move (among the points that took that many) are in the truth
(``aovs.flow_forward.rolling``).

Where it runs. An ideal camera (perspective, its own chief rays, no lens model in the truth) on a
JIT variant (llvm, cuda) keeps everything on Dr.Jit, in float64 as the numpy path: the chief rays'
points (:meth:`lenssim.rendering.renderer.Renderer.chief_ray_points`, ``chief_ray_points_moving``
with moving objects under a rolling shutter), both reprojections, the
rolling fixed point (one kernel, a loop per point) and the occlusion rays (traced in float32, as
every chief ray); only the float32 flow and the uint32 codes come back, and poses, times and K are
opaque kernel inputs, so the next frame compiles no kernel. A lens model's projection, and a
scalar variant, run in numpy (each iteration steps the points still moving), the same
arithmetic: on the 1080p rolling and global-shutter pans of ``benchmarks/bench_flow.py`` the two
give the same float32 flow bit for bit and the same codes (the float64 points differ by ≤ 1e-14 m:
fused multiply-adds).

Occlusion codes (uint32, ``occlusion_forward.code`` / ``occlusion_backward.code``): 0 visible in
the neighbour; 1 hidden there: a ray from the neighbour's camera centre (at p''s time) towards
P' meets a surface closer than (1 − :data:`OCCLUSION_REL_EPS`)·|P' − C'|, with every object
where it is at p''s time t' (a global shutter's: the scene at the neighbour's reference time; a
rolling shutter's with moving objects: the still part as it is and each moving part with the
segment shifted by −v·(t' − t_ref), per pixel:
:meth:`~lenssim.rendering.renderer.Renderer.occluded_moving`, so an occluder hides P' exactly
when it is in the way as p''s row is read); 2 leaves the frame: p' outside [−½, W − ½] ×
[−½, H − ½] (the outer edges of the edge pixels), or P' has no image there (behind the camera,
outside the lens's field); 3 no neighbour frame; 4 no surface (the chief ray hits nothing, or the
pixel has no ray). The flow is NaN for codes 3 and 4 and where P' has no image; it is given for
codes 1 and 2 otherwise.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from lenssim.base.errors import ConfigError
from lenssim.frame.projection import project_instant
from lenssim.motion import objects as moving_objects

#: The occlusion ray's relative margin: a surface counts as hiding P' when it is closer than
#: (1 − ε)·|P' − C'| (float32 positions and intersections are good to ~1e-7 relative).
OCCLUSION_REL_EPS = 1e-4
#: The rolling shutter's fixed point: each point takes at most this many steps, until a step moves
#: it by less than :data:`ROLLING_TOLERANCE_PX`.
ROLLING_ITERATIONS = 20
ROLLING_TOLERANCE_PX = 1e-6

VISIBLE, OCCLUDED, LEAVES, NO_FRAME, NO_SURFACE = 0, 1, 2, 3, 4
CODES = {
    VISIBLE: "visible in the other frame",
    OCCLUDED: "hidden in the other frame (a surface lies between its camera and the point)",
    LEAVES: "leaves the frame (its reprojection is outside [-1/2, W - 1/2] x [-1/2, H - 1/2], or it has none)",
    NO_FRAME: "no other frame (the first / last frame of a sequence, or a trajectory that ends)",
    NO_SURFACE: "no surface (the chief ray hits nothing, or the pixel has no ray)",
}


def wanted(scene) -> bool:
    return "flow" in scene.render.aovs


def check_flow(source: str, scene) -> None:
    """Refuse (one line, exit 2, naming ``render.aovs``) flow on a frame that has no motion and no
    sequence (nothing can move), or without a shutter (no time). Moving objects under a rolling
    shutter are followed exactly: each row sees them where they are at its own time
    (:func:`moving_parts`)."""
    if not wanted(scene):
        return
    cam = scene.camera
    camera_moves = cam.motion is not None and not cam.motion.is_static
    objects_move = bool(moving_objects.moving(scene))
    if not (camera_moves or objects_move or scene.render.flow_frames_ms is not None):
        raise ConfigError(
            source,
            "render.aovs",
            "'flow' needs motion: a moving [camera.motion], moving objects (velocity_m_s) or a frame of "
            "lenssim sequence (this frame is still: nothing moves between frames)",
        )
    if cam.shutter is None:
        raise ConfigError(source, "render.aovs", "'flow' needs [camera.shutter] (when the frames are exposed)")


def interval_s(scene) -> float:
    """Δ (s): ``render.flow_interval_ms``, else the frame's window (readout + exposure)."""
    if scene.render.flow_interval_ms is not None:
        return float(scene.render.flow_interval_ms) * 1e-3
    cam = scene.camera
    return float(cam.shutter.readout_s(cam.width, cam.height) + cam.shutter.exposure_s)


def neighbour(scene, camera, step: int):
    """The camera of the frame ``step`` (±1) frames away, or None when there is none."""
    dt = step * interval_s(scene)
    shutter = camera.shutter
    open_s = shutter.open_s + dt
    frames_ms = scene.render.flow_frames_ms
    if frames_ms is not None:
        half = 0.5 * abs(dt)
        if not (float(frames_ms[0]) * 1e-3 - half <= open_s <= float(frames_ms[1]) * 1e-3 + half):
            return None
    other = dataclasses.replace(camera, shutter=dataclasses.replace(shutter, open_s=open_s))
    motion = camera.motion
    if motion is not None and not getattr(motion, "hold_ends", True):
        first, last = motion.time_range_s
        start, end = other.shutter.window_s(camera.width, camera.height)
        slack = 1e-12 + 8.0 * float(np.spacing(max(abs(first), abs(last), abs(start), abs(end))))
        if start < first - slack or end > last + slack:
            return None
    return other


# -- times and poses --------------------------------------------------------------------------
def _lines(u, v, direction: str, width: int, height: int):
    """The continuous readout line (0: read first) of pixel coordinates u, v."""
    return {
        "top_to_bottom": lambda: v,
        "bottom_to_top": lambda: height - 1 - v,
        "left_to_right": lambda: u,
        "right_to_left": lambda: width - 1 - u,
    }[direction]()


def _moves(camera) -> bool:
    return camera.motion is not None and not camera.motion.is_static and camera.shutter is not None


def _rolling(camera) -> bool:
    return camera.shutter is not None and camera.shutter.is_rolling


def line_table(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times (L,) s, R world → camera (L, 3, 3), centres (L, 3) m) at each readout line's
    mid-exposure."""
    shutter = camera.shutter
    times = shutter.line_mid_s(np.arange(shutter.lines(camera.width, camera.height)))
    R_wc, centres = camera.motion.pose(times)
    return times, np.transpose(R_wc, (0, 2, 1)), centres


def reference_pose(camera) -> tuple[float, np.ndarray, np.ndarray]:
    """(the reference time s, R world → camera, centre m) of ``camera``'s frame."""
    t = camera.shutter.reference_time_s(camera.width, camera.height) if camera.shutter is not None else 0.0
    if not _moves(camera):
        return t, np.asarray(camera.rotation, np.float64), np.asarray(camera.centre, np.float64)
    R_wc, c = camera.motion.pose(np.array([t]))
    return t, R_wc[0].T, c[0]


def chief_camera(camera):
    """The camera of :meth:`lenssim.rendering.renderer.Renderer.chief_ray_planes`: a moving
    camera under a global shutter at its pose at the frame's reference time (what the truth's
    camera block holds); others as they are (a rolling shutter's lines: :func:`chief_pixel_poses`)."""
    if not _moves(camera) or _rolling(camera):
        return camera
    _, R, C = reference_pose(camera)
    return dataclasses.replace(camera, rotation=R, translation=-R @ C)


def chief_pixel_poses(camera):
    """For :meth:`lenssim.rendering.renderer.Renderer.chief_ray_planes`: None unless ``camera``
    moves under a rolling shutter; then ``poses(u, v)`` → (each pixel's readout line, R world →
    camera (L, 3, 3) and centre (L, 3) at each line's mid-exposure)."""
    if not (_moves(camera) and _rolling(camera)):
        return None
    _, R, C = line_table(camera)
    direction = camera.shutter.direction

    def rolling(u, v):
        line = np.rint(_lines(u, v, direction, camera.width, camera.height)).astype(np.int64)
        return line, R, C

    return rolling


def moving_parts(renderer, scene, camera):
    """The renderer's :meth:`~lenssim.rendering.renderer.Renderer.moving_parts` of ``scene`` at
    the frame's reference time when objects move under a rolling shutter (each row sees them at its
    own time: its chief rays meet them there, :meth:`chief_motion`); None otherwise (a global
    shutter's frame sees them at its reference time: :class:`objects_at`)."""
    if not (_rolling(camera) and moving_objects.moving(scene)):
        return None
    return renderer.moving_parts(scene, reference_pose(camera)[0])


def chief_motion(parts, camera):
    """``motion`` for :meth:`lenssim.rendering.renderer.Renderer.chief_ray_planes`: (``parts``,
    :func:`pixel_times` of ``camera``), or None without ``parts``."""
    if parts is None:
        return None
    return parts, lambda u, v: pixel_times(camera, u, v)


def device_pixel_times(camera):
    """:func:`pixel_times` on Dr.Jit: ``times(u, v)`` (float64 pixel coordinates) → each pixel's
    line's mid-exposure, the arithmetic of ``Shutter.line_mid_s`` (open + line·delay, + ½
    exposure) with the shutter's values opaque."""

    shutter, W, H = camera.shutter, camera.width, camera.height
    line_time = _device_line_time(shutter)
    return lambda u, v: line_time(_lines(u, v, shutter.direction, W, H))


def _device_line_time(shutter):
    """``Shutter.line_mid_s`` of a rolling shutter on Dr.Jit (continuous lines; values opaque)."""
    import drjit as dr
    import mitsuba as mi

    open_s = dr.opaque(mi.Float64, float(shutter.open_s))
    delay = dr.opaque(mi.Float64, float(shutter.line_delay_s))
    half = dr.opaque(mi.Float64, 0.5 * float(shutter.exposure_s))
    return lambda line: open_s + line * delay + half


def pixel_times(camera, u, v) -> np.ndarray:
    """Each pixel's time (s): its line's mid-exposure (rolling), else the reference time."""
    if _rolling(camera):
        line = _lines(u, v, camera.shutter.direction, camera.width, camera.height)
        return camera.shutter.line_mid_s(line)
    return np.full(np.shape(u), reference_pose(camera)[0])


# -- the reprojection -------------------------------------------------------------------------
def projector(truth: dict):
    """camera-frame points (N, 3) → pixels (N, 2) through the truth's camera and lens model (the
    mapping of ``lenssim.project``, green channel): K directly for an ideal perspective camera
    (NaN behind it), the lens's own projection with a lens, ``lenssim.project`` otherwise."""
    from lenssim.camera.model import camera_from_truth
    from lenssim.lens.config import lens_from_truth
    from lenssim.lens.warp import project_points

    still = still_truth(truth)
    camera = camera_from_truth(still)
    lens_truth = truth.get("lens") if isinstance(truth.get("lens"), dict) else None
    if lens_truth and lens_truth.get("system"):
        return lambda x: project_instant(x, still)
    if lens_truth:
        lens, K, size = lens_from_truth(lens_truth), camera.K, (camera.width, camera.height)
        return lambda x: project_points(x, K, size, lens, 1)
    if not camera.is_perspective:
        return lambda x: project_instant(x, still)
    fx, s, cx, fy, cy = camera.K[0, 0], camera.K[0, 1], camera.K[0, 2], camera.K[1, 1], camera.K[1, 2]

    def pinhole(x):
        with np.errstate(all="ignore"):
            z = np.where(x[:, 2] > 0, x[:, 2], np.nan)
            a, b = x[:, 0] / z, x[:, 1] / z
            return np.stack([fx * a + s * b + cx, fy * b + cy], -1)

    pinhole.K = (float(fx), float(s), float(cx), float(fy), float(cy))  # type: ignore[attr-defined]
    return pinhole


def _to_camera(x, R, C):
    """R·(x − C) for points x (N, 3) (einsum: 3× faster than broadcast products, 12× than numpy's
    (N, 3) @ (3, 3) at 2 M points here)."""
    return np.einsum("nj,ij->ni", x - C, R)


def reproject(points, velocities, t_points, other, project) -> tuple[np.ndarray, np.ndarray, dict]:
    """(p' (N, 2) px, C' (N, 3) m: the other camera's centre at p''s time, info) of world points
    (N, 3) seen at times ``t_points`` (N,) moving at ``velocities`` (N, 3) m/s or None, in the frame
    of ``other`` (a Camera); ``project``: :func:`projector` of the frame's truth. ``info``: the
    rolling shutter's steps and last largest move (px). numpy float64, every lens model
    (:func:`reproject_device`: an ideal camera's on Dr.Jit). :func:`reproject_at` also gives the
    time of p''s row."""
    uv, centres, _, info = reproject_at(points, velocities, t_points, other, project)
    return uv, centres, info


def reproject_at(points, velocities, t_points, other, project) -> tuple[np.ndarray, np.ndarray, Any, dict]:
    """:func:`reproject` and the time (N,) s of each p': its row's mid-exposure, where the point
    P + v·(t' − t) is taken (None where that is the other frame's reference time: a global shutter,
    or nothing moving but the camera). Under a rolling shutter the point moves on with its velocity
    as the line time changes, and the pose follows a moving camera: the fixed point of the module
    docstring, one step re-projecting both the point and the pose at the line of the last p'."""
    t_ref, R0, C0 = reference_pose(other)
    n = len(points)
    x = points if velocities is None else points + velocities * (t_ref - t_points)[:, None]
    moves = _moves(other)
    objects = velocities is not None and _rolling(other)
    if not (_rolling(other) and (moves or objects)):
        return project(_to_camera(x, R0, C0)), np.broadcast_to(C0, (n, 3)), None, {}
    shutter = other.shutter
    direction, W, H = shutter.direction, other.width, other.height
    lines = shutter.lines(W, H)
    if moves:
        _, R, C = line_table(other)
        table = _line_rows(R, C)
    uv = project(_to_camera(x, R0, C0))
    line = np.full(n, 0.5 * (lines - 1))
    active = np.arange(n)  # the points still moving by ≥ the tolerance: only they take the next step
    step, steps = math.inf, 0
    while steps < ROLLING_ITERATIONS and len(active):
        at = _lines(uv[active, 0], uv[active, 1], direction, W, H)
        at = np.clip(np.where(np.isfinite(at), at, 0.5 * (lines - 1)), 0.0, lines - 1.0)
        line[active] = at
        X = points[active]
        if objects:  # where the point is when that line is read
            X = X + velocities[active] * (shutter.line_mid_s(at) - t_points[active])[:, None]
        if moves:
            i = np.minimum(at.astype(np.int64), max(lines - 2, 0))
            Mi = table[i]
            M = Mi + (at - i)[:, None] * (table[np.minimum(i + 1, lines - 1)] - Mi)
            cam = M[:, 0:3] * X[:, 0:1] + M[:, 3:6] * X[:, 1:2] + M[:, 6:9] * X[:, 2:3] + M[:, 9:12]
        else:
            cam = _to_camera(X, R0, C0)
        new = project(cam)
        moved = np.abs(new - uv[active]).max(axis=1)
        finite = np.isfinite(moved)
        step = float(moved[finite].max()) if finite.any() else 0.0
        uv[active] = new
        steps += 1
        active = active[finite & (moved >= ROLLING_TOLERANCE_PX)]
    if moves:
        i = np.minimum(line.astype(np.int64), max(lines - 2, 0))
        a = (line - i)[:, None]
        centres = C[i] + a * (C[np.minimum(i + 1, lines - 1)] - C[i])
    else:
        centres = np.broadcast_to(C0, (n, 3))
    times = shutter.line_mid_s(line) if objects else None
    return uv, centres, times, {"steps": steps, "last_step_px": step}


def _line_rows(R, C) -> np.ndarray:
    """(L, 12) per readout line: [R's columns | t], t = −R·C, so that a point's camera coordinates
    at line l are R_l·X + t_l, lerped between the two lines around its continuous line (as
    lenssim.project's poses; the matrix lerp's error is ~(ω·line delay)²/8, ~1e-10 rad)."""
    return np.concatenate([R[:, :, 0], R[:, :, 1], R[:, :, 2], -np.einsum("lij,lj->li", R, C)], axis=1)


def still_truth(truth: dict) -> dict:
    """``truth`` with an identity pose and no exposure: projects camera-frame points."""
    out = dict(truth, camera=dict(truth["camera"], R=np.eye(3).tolist(), t=[0.0, 0.0, 0.0]))
    out.pop("exposure", None)
    return out


# -- the frame's flow -------------------------------------------------------------------------
def frame_flow(scene, renderer, camera, truth, position, velocities=None, parts=None) -> tuple[dict, dict]:
    """The frame's flow planes and their truth entries.

    ``position``: the chief rays' surface points, the ``ray_point`` plane (H, W, 3) float64 (NaN:
    none; the flow in numpy) or :class:`DevicePoints` (an ideal camera's, the flow on Dr.Jit;
    brought to the host where the truth's lens model projects); ``velocities`` (H, W, 3) m/s of
    moving objects' points (None: nothing else moves; a :class:`DevicePoints` with its own
    velocities uses those); ``renderer``: the loaded scene the occlusion rays are traced in (a
    global shutter's moving objects loaded at each neighbour's reference time). Under a rolling
    shutter with moving objects the points are each pixel's at its own time (traced in ``parts``,
    :func:`moving_parts`, made here when not given) and the occlusion rays are traced in
    ``parts`` with the objects at each ray's time. Returns ({"flow_forward": (H, W, 2) float32,
    "flow_backward", "occlusion_forward": (H, W) uint32, "occlusion_backward"}, {plane: its truth
    entry's additions})."""
    project = projector(truth)
    K = getattr(project, "K", None)
    if isinstance(position, DevicePoints):
        parts = position.parts if position.parts is not None else parts
        if K is None:  # a lens model projects: on the host
            if velocities is None and position.velocity is not None:
                velocities = np.array(position.velocity, np.float64).T.reshape(*position.shape, 3)
            position = position.host()
    if parts is None and velocities is not None:
        parts = moving_parts(renderer, scene, camera)
    flows: _DeviceFlows | _HostFlows
    if isinstance(position, DevicePoints):
        H, W = position.shape
        flows = _DeviceFlows(scene, renderer, camera, position, velocities, K, parts)
    else:
        H, W = position.shape[:2]
        flows = _HostFlows(scene, renderer, camera, position, velocities, project, parts)
    planes: dict[str, np.ndarray] = {}
    entries: dict[str, dict] = {}
    for name, step in (("forward", 1), ("backward", -1)):
        other = neighbour(scene, camera, step)
        entry: dict[str, Any] = {"to_frame": "next" if step > 0 else "previous"}
        if other is None:
            flow = np.full((H, W, 2), np.nan, np.float32)
            code = np.where(flows.surface(), NO_FRAME, NO_SURFACE).astype(np.uint32).reshape(H, W)
            entry["other_frame"] = None
        else:
            flow, code, info = flows.towards(other)
            entry.update(_other_frame_entry(other, info, W, H))
        planes[f"flow_{name}"] = flow
        planes[f"occlusion_{name}"] = code
        entries[f"flow_{name}"] = dict(entry, interval_s=interval_s(scene))
        entries[f"occlusion_{name}"] = {
            "to_frame": entry["to_frame"],
            "codes": {str(k): text for k, text in CODES.items()},
            "occlusion_rel_eps": OCCLUSION_REL_EPS,
        }
    return planes, entries


def _other_frame_entry(other, info: dict, W: int, H: int) -> dict:
    """The flow entry's ``other_frame`` (its opening, reference time, window) and ``rolling`` (the
    fixed point's steps, last largest move and tolerance; only under a rolling shutter)."""
    entry: dict[str, Any] = {
        "other_frame": {
            "open_s": other.shutter.open_s,
            "reference_time_s": reference_pose(other)[0],
            "window_s": list(other.shutter.window_s(W, H)),
        }
    }
    if info:
        entry["rolling"] = {
            "steps": info["steps"],
            "last_step_px": info["last_step_px"],
            "tolerance_px": ROLLING_TOLERANCE_PX,
        }
    return entry


def _codes(inside, hidden):
    """The occlusion codes of surface points: LEAVES outside, else OCCLUDED where hidden, else VISIBLE."""
    return np.where(~inside, LEAVES, np.where(hidden, OCCLUDED, VISIBLE)).astype(np.uint32)


class _HostFlows:
    """The flow towards each neighbour in numpy float64 (:func:`reproject`): any lens model."""

    def __init__(self, scene, renderer, camera, position, velocities, project, parts=None):
        H, W = position.shape[:2]
        v, u = np.mgrid[0:H, 0:W].astype(np.float64)
        u, v = u.ravel(), v.ravel()
        points = position.reshape(-1, 3).astype(np.float64)
        self.mask = np.isfinite(points).all(axis=1)
        every = bool(self.mask.all())  # no copies where every pixel has a surface
        self.vel = None if velocities is None else velocities.reshape(-1, 3).astype(np.float64)[self.mask]
        self.pts = points if every else points[self.mask]
        self.centre_px = np.stack([u, v], -1) if every else np.stack([u[self.mask], v[self.mask]], -1)
        self.t_here = pixel_times(camera, u, v) if every else pixel_times(camera, u[self.mask], v[self.mask])
        self.scene, self.renderer, self.project, self.shape = scene, renderer, project, (H, W)
        self.parts = parts  # a rolling shutter's moving objects (moving_parts), else None

    def surface(self) -> np.ndarray:
        """(H·W,) bool: the pixels whose chief ray meets a surface."""
        return self.mask

    def towards(self, other) -> tuple[np.ndarray, np.ndarray, dict]:
        """(flow (H, W, 2) float32, codes (H, W) uint32, the rolling info) towards ``other``."""
        H, W = self.shape
        pts, vel, t_here = self.pts, self.vel, self.t_here
        uv, centres, t_other, info = reproject_at(pts, vel, t_here, other, self.project)
        t_ref = reference_pose(other)[0]
        flow = np.full((H * W, 2), np.nan, np.float32)
        code = np.full(H * W, NO_SURFACE, np.uint32)
        flow[self.mask] = uv - self.centre_px
        inside = (  # NaN compares False: no image is outside
            (uv[:, 0] >= -0.5) & (uv[:, 0] <= W - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= H - 0.5)
        )
        if t_other is not None:  # moving objects under a rolling shutter: each point at its row's time
            targets = pts + vel * (t_other - t_here)[:, None]
        else:
            targets = pts if vel is None else pts + vel * (t_ref - t_here)[:, None]
        hidden = np.zeros(len(targets), bool)
        if inside.any():
            origins = centres[0] if centres.strides[0] == 0 else centres[inside]  # one centre: a still one
            if t_other is not None:  # the occluders where they are when p''s row is read
                parts = self.parts
                hidden[inside] = self.renderer.occluded_moving(
                    origins, targets[inside], parts, t_other[inside], OCCLUSION_REL_EPS
                )
            else:
                with objects_at(self.renderer, self.scene, t_ref if vel is not None else None):
                    hidden[inside] = self.renderer.occluded(origins, targets[inside], OCCLUSION_REL_EPS)
        code[self.mask] = _codes(inside, hidden)
        return flow.reshape(H, W, 2), code.reshape(H, W), info


# -- an ideal camera's flow on Dr.Jit ---------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DevicePoints:
    """The chief rays' surface points kept on the device (:func:`device_points`): ``points`` a
    float64 ``mi.Point3d`` (world, m) per pixel, row-major, NaN where ``hit`` (``mi.Bool``) is
    False; ``shape`` (H, W); ``velocity``: a rolling shutter's moving objects: the float64
    ``mi.Vector3d`` (m/s) of the object each ray met, from the same trace (0 for a still surface),
    and ``parts`` they were traced in (:func:`moving_parts`); None otherwise."""

    points: Any
    hit: Any
    shape: tuple[int, int]
    velocity: Any = None
    parts: Any = None

    def host(self) -> np.ndarray:
        """(H, W, 3) float64: the ``ray_point`` plane."""
        return np.array(self.points, np.float64).T.reshape(*self.shape, 3)


def on_device(renderer, camera, rays, origins) -> bool:
    """Whether the frame's chief-ray points and flow stay on Dr.Jit: a JIT variant and an ideal
    camera's chief rays (perspective, K⁻¹·(u, v, 1) from its centre; ``rays`` and ``origins``, a
    lens's own chief rays, None)."""
    return (
        _backend(renderer) is not None
        and rays is None
        and origins is None
        and camera.is_perspective
        and camera.lens_system is None
    )


def device_points(renderer, camera, parts=None) -> DevicePoints:
    """The chief rays' surface points of ``camera``'s frame on the device (:func:`on_device`
    holds): each ray from the pose of its pixel's time (:func:`chief_camera`,
    :func:`chief_line_poses`), as the ``ray_point`` plane has them; with ``parts``
    (:func:`moving_parts`: objects moving under a rolling shutter) meeting the moving objects
    where they are at its pixel's time, and the velocity of the object it meets kept."""
    shape = (camera.height, camera.width)
    if parts is None:
        points, hit = renderer.chief_ray_points(chief_camera(camera), chief_line_poses(camera))
        return DevicePoints(points, hit, shape)
    points, hit, velocity = renderer.chief_ray_points_moving(
        chief_camera(camera), chief_line_poses(camera), parts, device_pixel_times(camera)
    )
    return DevicePoints(points, hit, shape, velocity, parts)


def chief_line_poses(camera):
    """:func:`chief_pixel_poses` for :meth:`lenssim.rendering.renderer.Renderer.chief_ray_points`:
    None unless ``camera`` moves under a rolling shutter; then (``line_of(u, v)``: each pixel's
    readout line from Dr.Jit pixel coordinates, R world → camera (L, 3, 3), centres (L, 3) m)."""
    if not (_moves(camera) and _rolling(camera)):
        return None
    import drjit as dr

    _, R, C = line_table(camera)
    direction, W, H = camera.shutter.direction, camera.width, camera.height
    return (lambda u, v: dr.round(_lines(u, v, direction, W, H))), R, C


class _DeviceFlows:
    """The flow towards each neighbour on Dr.Jit (float64; the occlusion rays in float32) for an
    ideal camera (``K``: fx, s, cx, fy, cy): only the float32 flow and uint32 codes come back.
    Poses, times and K enter the kernels as opaque values: a new frame compiles nothing."""

    def __init__(self, scene, renderer, camera, surface: DevicePoints, velocities, K, parts=None):
        import drjit as dr
        import mitsuba as mi

        self.vel: Any = None  # mi.Vector3d m/s per pixel
        self.t_here: Any = reference_pose(camera)[0]  # moving objects: a global shutter's reference time
        if surface.velocity is not None:  # a rolling shutter's: from the very trace of the points
            self.vel = surface.velocity
        elif velocities is not None:
            self.vel = mi.Vector3d(*(mi.Float64(np.ascontiguousarray(velocities[..., k].ravel())) for k in range(3)))
        self.parts = parts if self.vel is not None and _rolling(camera) else None
        if self.parts is not None:  # each pixel seen at its own line's time
            u, v = _pixel_centres(mi, camera.width, camera.height)
            self.t_here = device_pixel_times(camera)(u, v)
        self.K = tuple(dr.opaque(mi.Float64, float(k)) for k in K)
        self.scene, self.renderer, self.points = scene, renderer, surface

    def surface(self) -> np.ndarray:
        """(H·W,) bool: the pixels whose chief ray meets a surface."""
        return np.array(self.points.hit, bool)

    def towards(self, other) -> tuple[np.ndarray, np.ndarray, dict]:
        """(flow (H, W, 2) float32, codes (H, W) uint32, the rolling info) towards ``other``."""
        import drjit as dr
        import mitsuba as mi

        H, W = self.points.shape
        hit = self.points.hit
        if self.parts is not None and _rolling(other):  # moving objects, each row at its own time
            u, v, centres, t_other, info = reproject_device_moving(
                self.points.points, self.vel, self.t_here, other, self.K
            )
            targets = self.points.points + self.vel * (t_other - self.t_here)
            inside = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)  # NaN compares False
            dt = t_other - dr.opaque(mi.Float64, float(self.parts.time_s))
            hidden = self.renderer.occluded_points_moving(
                centres, targets, hit & inside, self.parts, dt, OCCLUSION_REL_EPS
            )
            flow, code = _planes_to_host(hit, inside, hidden, u, v, (H, W))
            return flow, code, info
        t_ref = reference_pose(other)[0]
        targets = self.points.points
        if self.vel is not None:
            targets = targets + self.vel * dr.opaque(mi.Float64, t_ref - self.t_here)
        u, v, centres, info = reproject_device(targets, other, self.K)
        inside = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)  # NaN compares False
        with objects_at(self.renderer, self.scene, t_ref if self.vel is not None else None):
            hidden = self.renderer.occluded_points(centres, targets, hit & inside, OCCLUSION_REL_EPS)
        flow, code = _planes_to_host(hit, inside, hidden, u, v, (H, W))
        return flow, code, info


def _planes_to_host(hit, inside, hidden, u, v, shape) -> tuple[np.ndarray, np.ndarray]:
    """(flow (H, W, 2) float32, codes (H, W) uint32) from the device's p' = (u, v) and masks (one
    kernel, then the only copies to the host): NaN flow and NO_SURFACE off the surfaces."""
    import drjit as dr
    import mitsuba as mi

    H, W = shape
    code = dr.select(inside, dr.select(hidden, mi.UInt32(OCCLUDED), mi.UInt32(VISIBLE)), mi.UInt32(LEAVES))
    code = dr.select(hit, code, mi.UInt32(NO_SURFACE))
    pixel_u, pixel_v = _pixel_centres(mi, W, H)
    flow_u = mi.Float(dr.select(hit, u - pixel_u, dr.nan))
    flow_v = mi.Float(dr.select(hit, v - pixel_v, dr.nan))
    dr.eval(flow_u, flow_v, code)
    flow = np.stack([np.asarray(flow_u), np.asarray(flow_v)], -1).reshape(H, W, 2)
    return flow, np.array(code, np.uint32).reshape(H, W)


def _pixel_centres(mi, W: int, H: int):
    """(u, v) float64 of every pixel, row-major (OpenCV: pixel (0, 0)'s centre at (0, 0))."""
    import drjit as dr

    index = dr.arange(mi.UInt32, W * H)
    row = index // W
    return mi.Float64(index - row * W), mi.Float64(row)


def _pinhole_device(K, x):
    """(u, v) of camera-frame points ``x`` (``mi.Vector3d``) through K (fx, s, cx, fy, cy); NaN
    behind the camera (the arithmetic of :func:`projector`'s pinhole)."""
    import drjit as dr

    fx, s, cx, fy, cy = K
    z = dr.select(x.z > 0, x.z, dr.nan)
    a, b = x.x / z, x.y / z
    return fx * a + s * b + cx, fy * b + cy


def reproject_device(points, other, K) -> tuple[Any, Any, Any, dict]:
    """:func:`reproject` of an ideal camera (``K``: opaque fx, s, cx, fy, cy) on Dr.Jit, float64:
    (u, v px, C' ``mi.Point3d``, info) of world points ``points`` (``mi.Point3d``, already moved
    to ``other``'s reference time) in the frame of ``other``: a global shutter's lazy (evaluated
    in the caller's kernel), a rolling one's from its fixed point (:func:`_rolling_fixed_point`,
    one kernel of its own)."""
    import drjit as dr
    import mitsuba as mi

    _, R0, C0 = reference_pose(other)
    centre = dr.opaque(mi.Point3d, C0.tolist())
    camera_from_world = dr.opaque(mi.Matrix3f64, R0.tolist())
    u, v = _pinhole_device(K, mi.Vector3d(camera_from_world @ (points - centre)))
    if not (_moves(other) and _rolling(other)):
        return u, v, centre, {}
    _, R, C = line_table(other)
    u, v, line, info = _rolling_fixed_point(mi, points, u, v, _line_rows(R, C), other, K)
    C_lines = [mi.Float64(np.ascontiguousarray(C[:, k])) for k in range(3)]
    return u, v, mi.Point3d(*_lerp_lines(mi, C_lines, line)), info


def reproject_device_moving(points, velocity, t_points, other, K) -> tuple[Any, Any, Any, Any, dict]:
    """:func:`reproject_at` of an ideal camera on Dr.Jit under a rolling shutter with moving
    objects: (u, v px, C' ``mi.Point3d``, t' ``mi.Float64`` s: the time of p''s row, info) of the
    points ``points`` (``mi.Point3d``, world) seen at ``t_points`` (``mi.Float64`` s) moving at
    ``velocity`` (``mi.Vector3d`` m/s): the fixed point (:func:`_rolling_fixed_point`) moves each
    point to its line's time, and a moving camera's pose to its line, at every step."""
    import drjit as dr
    import mitsuba as mi

    t_ref, R0, C0 = reference_pose(other)
    centre = dr.opaque(mi.Point3d, C0.tolist())
    camera_from_world = dr.opaque(mi.Matrix3f64, R0.tolist())
    moved = points + velocity * (dr.opaque(mi.Float64, float(t_ref)) - t_points)
    u, v = _pinhole_device(K, mi.Vector3d(camera_from_world @ (moved - centre)))
    line_time = _device_line_time(other.shutter)
    rows, C = None, None
    if _moves(other):
        _, R, C = line_table(other)
        rows = _line_rows(R, C)
    lines = other.shutter.lines(other.width, other.height)
    motion = (velocity, t_points, line_time, camera_from_world, centre)
    u, v, line, info = _rolling_fixed_point(mi, points, u, v, rows, other, K, motion, lines)
    if C is not None:
        centre = mi.Point3d(*_lerp_lines(mi, [mi.Float64(np.ascontiguousarray(C[:, k])) for k in range(3)], line))
    return u, v, centre, line_time(line), info


def _rolling_fixed_point(mi, points, u, v, rows, other, K, motion=None, lines=None) -> tuple[Any, Any, Any, dict]:
    """The rolling fixed point of :func:`reproject` from p' = (u, v) at the reference pose, each
    point stepping in a loop of its own (one kernel for all) until its step moves it by less than
    :data:`ROLLING_TOLERANCE_PX` or is NaN, at most :data:`ROLLING_ITERATIONS` steps: the points
    and steps of the numpy loop over the points still moving. ``rows``: :func:`_line_rows` (None:
    a still camera, at ``motion``'s pose). ``motion`` (moving objects): (velocity, the points'
    times, line → time, R world → camera, centre): each step takes the point where it is at its
    line's time; ``lines``: the readout's lines (default: the rows of ``rows``).
    Returns (u, v, the line of the last step's pose, info), info's steps and move evaluated."""
    import drjit as dr

    lines = len(rows) if lines is None else lines
    table = None if rows is None else [mi.Float64(np.ascontiguousarray(column)) for column in rows.T]
    direction, W, H = other.shutter.direction, other.width, other.height

    def moving(u, v, line, steps, last, going):
        return going

    def at_line(line):
        """Camera-frame coordinates of the points at ``line``."""
        if motion is None:
            return _camera_at_line(mi, table, line, points)
        velocity, t_points, line_time, camera_from_world, centre = motion
        X = points + velocity * (line_time(line) - t_points)
        if table is None:
            return mi.Vector3d(camera_from_world @ (X - centre))
        return _camera_at_line(mi, table, line, X)

    def step(u, v, line, steps, last, going):
        line = _lines(u, v, direction, W, H)
        line = dr.clip(dr.select(dr.isfinite(line), line, 0.5 * (lines - 1)), 0.0, lines - 1.0)
        nu, nv = _pinhole_device(K, at_line(line))
        moved = dr.maximum(dr.abs(nu - u), dr.abs(nv - v))
        finite = dr.isfinite(moved)
        steps = steps + 1
        going = finite & (moved >= ROLLING_TOLERANCE_PX) & (steps < ROLLING_ITERATIONS)
        return nu, nv, line, steps, dr.select(finite, moved, 0.0), going

    start = (u, v, mi.Float64(0.5 * (lines - 1)), mi.UInt32(0), mi.Float64(0.0), mi.Bool(True))
    u, v, line, steps, last, _ = dr.while_loop(start, moving, step, label="rolling_fixed_point")
    dr.eval(u, v, line, steps, last)
    most = int(dr.max(steps)[0])
    # the largest move of the last iteration: among the points that took as many steps as any
    largest = float(dr.max(dr.select(steps == most, last, 0.0))[0])
    return u, v, line, {"steps": most, "last_step_px": largest}


def _lerp_lines(mi, columns, line) -> list:
    """Each per-line column (``mi.Float64`` (L,)) lerped at the continuous ``line`` of each lane."""
    import drjit as dr

    lines = dr.width(columns[0])
    i = mi.UInt32(dr.minimum(dr.floor(line), max(lines - 2, 0)))
    j = dr.minimum(i + 1, lines - 1)
    a = line - mi.Float64(i)
    out = []
    for column in columns:
        lo = dr.gather(mi.Float64, column, i)
        out.append(lo + a * (dr.gather(mi.Float64, column, j) - lo))
    return out


def _camera_at_line(mi, table, line, X):
    """Camera-frame coordinates R_l·X + t_l of world points ``X`` at their continuous readout
    ``line``, the pose [R's columns | t] (:func:`_line_rows`, as Dr.Jit columns) lerped there."""
    M = _lerp_lines(mi, table, line)
    return mi.Vector3d(
        M[0] * X.x + M[3] * X.y + M[6] * X.z + M[9],
        M[1] * X.x + M[4] * X.y + M[7] * X.z + M[10],
        M[2] * X.x + M[5] * X.y + M[8] * X.z + M[11],
    )


def _backend(renderer) -> str | None:
    """The Dr.Jit backend of the renderer's variant ("llvm", "cuda"), None for a scalar one."""
    variant = str(getattr(renderer, "variant", ""))
    return "cuda" if variant.startswith("cuda") else "llvm" if variant.startswith("llvm") else None


class objects_at:
    """Within: the renderer's loaded scene has its moving objects at ``time_s`` (None: as it is)."""

    def __init__(self, renderer, scene, time_s):
        self.renderer, self.scene, self.time_s = renderer, scene, time_s

    def __enter__(self):
        if self.time_s is not None:
            self.renderer.reload(moving_objects.scene_at(self.scene, self.time_s))

    def __exit__(self, *exc):
        if self.time_s is not None:
            self.renderer.reload(self.scene)


def object_velocities(scene, instances, instance_plane) -> np.ndarray | None:
    """(H, W, 3) m/s: the velocity of the object each pixel's chief ray hits (0 elsewhere), from
    the instance plane and the scene's instances; None when no object moves."""
    movers = moving_objects.moving(scene)
    if not movers:
        return None
    table = np.zeros((max((inst.id for inst in instances), default=0) + 1, 3))
    for inst in instances:
        key = inst.shape_key
        if key.startswith("object_"):
            i = int(key.split("_", 1)[1])
            if i in movers:
                table[inst.id] = np.asarray(scene.objects[i]["velocity_m_s"], np.float64)
    return table[instance_plane]
