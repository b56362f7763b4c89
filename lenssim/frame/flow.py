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
exactly and projects back to the pixel centre to ~1e-12 px); a moving camera
casts each pixel's ray from its pose at the pixel's time (global shutter: the frame's reference
time; rolling: the pixel's readout line's mid-exposure), a moving object's point moves on with
its velocity, P' = P + v·(t' − t). P' is projected with the neighbour's camera through the full
lens model (``lenssim.project``'s mapping, green channel): p'. The flow is p' − p, p the pixel
centre (OpenCV pixels: x right, y down), in output pixels.

Rolling shutter. The neighbour's pose depends on the row p' lands on, whose time depends on p':
p' = proj(P'(t(p')), pose(t(p'))), with t(line) the line's mid-exposure, lines continuous (the
pose between two lines' times interpolated, as ``lenssim.project`` does). It is solved by
fixed-point iteration from the projection at the neighbour's reference pose; each step shrinks
the error by the image's speed across the lines times the line delay (lines moved per line read),
so it converges when that is below 1, which any motion slower than the readout sweep satisfies;
each point steps until a step moves it by less than :data:`ROLLING_TOLERANCE_PX` (or its
projection is NaN), at most :data:`ROLLING_ITERATIONS` steps. The steps taken (the most any point
took) and the last step's largest move (among the points that took that many) are in the truth
(``aovs.flow_forward.rolling``).

Where it runs. An ideal camera (perspective, its own chief rays, no lens model in the truth) on a
JIT variant (llvm, cuda) keeps everything on Dr.Jit, in float64 as the numpy path: the chief rays'
points (:meth:`lenssim.rendering.renderer.Renderer.chief_ray_points`), both reprojections, the
rolling fixed point (one kernel, a loop per point) and the occlusion rays (traced in float32, as
every chief ray); only the float32 flow and the uint32 codes come back, and poses, times and K are
opaque kernel inputs, so the next frame compiles no kernel. A lens model's projection, and a
scalar variant, run in numpy (each iteration steps the points still moving), the same
arithmetic: on the 1080p rolling and global-shutter pans of ``benchmarks/bench_flow.py`` the two
give the same float32 flow bit for bit and the same codes (the float64 points differ by ≤ 1e-14 m:
fused multiply-adds).

Occlusion codes (uint32, ``occlusion_forward.code`` / ``occlusion_backward.code``): 0 visible in
the neighbour; 1 hidden there: a ray from the neighbour's camera centre (at p''s time) towards
P' meets a surface closer than (1 − :data:`OCCLUSION_REL_EPS`)·|P' − C'| (the scene at the
neighbour's reference time); 2 leaves the frame: p' outside [−½, W − ½] × [−½, H − ½] (the outer
edges of the edge pixels), or P' has no image there (behind the camera, outside the lens's field);
3 no neighbour frame; 4 no surface (the chief ray hits nothing, or the pixel has no ray). The flow
is NaN for codes 3 and 4 and where P' has no image; it is given for codes 1 and 2 otherwise.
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
    sequence (nothing can move), without a shutter (no time), or with moving objects under a
    rolling shutter (their rows see different scenes: not made)."""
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
    if objects_move and cam.shutter.kind == "rolling":
        raise ConfigError(
            source,
            "render.aovs",
            "'flow' with moving objects under a rolling shutter is not supported (a global shutter is)",
        )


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
    (:func:`reproject_device`: an ideal camera's on Dr.Jit)."""
    t_ref, R0, C0 = reference_pose(other)
    n = len(points)
    x = points if velocities is None else points + velocities * (t_ref - t_points)[:, None]
    if not (_moves(other) and _rolling(other)):
        return project(_to_camera(x, R0, C0)), np.broadcast_to(C0, (n, 3)), {}
    if velocities is not None:  # check_flow refuses it: each row would see the objects elsewhere
        raise ValueError("flow: moving objects under a rolling shutter")
    times, R, C = line_table(other)
    lines = len(times)
    table = _line_rows(R, C)
    direction, W, H = other.shutter.direction, other.width, other.height
    uv = project(_to_camera(points, R0, C0))
    line = np.full(n, 0.5 * (lines - 1))
    active = np.arange(n)  # the points still moving by ≥ the tolerance: only they take the next step
    step, steps = math.inf, 0
    while steps < ROLLING_ITERATIONS and len(active):
        at = _lines(uv[active, 0], uv[active, 1], direction, W, H)
        at = np.clip(np.where(np.isfinite(at), at, 0.5 * (lines - 1)), 0.0, lines - 1.0)
        line[active] = at
        i = np.minimum(at.astype(np.int64), max(lines - 2, 0))
        Mi = table[i]
        M = Mi + (at - i)[:, None] * (table[np.minimum(i + 1, lines - 1)] - Mi)
        X = points[active]
        cam = M[:, 0:3] * X[:, 0:1] + M[:, 3:6] * X[:, 1:2] + M[:, 6:9] * X[:, 2:3] + M[:, 9:12]
        new = project(cam)
        moved = np.abs(new - uv[active]).max(axis=1)
        finite = np.isfinite(moved)
        step = float(moved[finite].max()) if finite.any() else 0.0
        uv[active] = new
        steps += 1
        active = active[finite & (moved >= ROLLING_TOLERANCE_PX)]
    i = np.minimum(line.astype(np.int64), max(lines - 2, 0))
    a = (line - i)[:, None]
    centres = C[i] + a * (C[np.minimum(i + 1, lines - 1)] - C[i])
    return uv, centres, {"steps": steps, "last_step_px": step}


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
def frame_flow(scene, renderer, camera, truth, position, velocities=None) -> tuple[dict, dict]:
    """The frame's flow planes and their truth entries.

    ``position``: the chief rays' surface points, the ``ray_point`` plane (H, W, 3) float64 (NaN:
    none; the flow in numpy) or :class:`DevicePoints` (an ideal camera's, the flow on Dr.Jit;
    brought to the host where the truth's lens model projects); ``velocities`` (H, W, 3) m/s of
    moving objects' points (None: nothing else moves); ``renderer``: the loaded scene the
    occlusion rays are traced in (for moving objects loaded at each neighbour's reference time).
    Returns ({"flow_forward": (H, W, 2) float32, "flow_backward", "occlusion_forward": (H, W)
    uint32, "occlusion_backward"}, {plane: its truth entry's additions})."""
    project = projector(truth)
    K = getattr(project, "K", None)
    if isinstance(position, DevicePoints) and K is None:  # a lens model projects: on the host
        position = position.host()
    flows: _DeviceFlows | _HostFlows
    if isinstance(position, DevicePoints):
        H, W = position.shape
        flows = _DeviceFlows(scene, renderer, camera, position, velocities, K)
    else:
        H, W = position.shape[:2]
        flows = _HostFlows(scene, renderer, camera, position, velocities, project)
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

    def __init__(self, scene, renderer, camera, position, velocities, project):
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

    def surface(self) -> np.ndarray:
        """(H·W,) bool: the pixels whose chief ray meets a surface."""
        return self.mask

    def towards(self, other) -> tuple[np.ndarray, np.ndarray, dict]:
        """(flow (H, W, 2) float32, codes (H, W) uint32, the rolling info) towards ``other``."""
        H, W = self.shape
        pts, vel, t_here = self.pts, self.vel, self.t_here
        uv, centres, info = reproject(pts, vel, t_here, other, self.project)
        t_ref = reference_pose(other)[0]
        flow = np.full((H * W, 2), np.nan, np.float32)
        code = np.full(H * W, NO_SURFACE, np.uint32)
        flow[self.mask] = uv - self.centre_px
        inside = (  # NaN compares False: no image is outside
            (uv[:, 0] >= -0.5) & (uv[:, 0] <= W - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= H - 0.5)
        )
        targets = pts if vel is None else pts + vel * (t_ref - t_here)[:, None]
        hidden = np.zeros(len(targets), bool)
        if inside.any():
            with objects_at(self.renderer, self.scene, t_ref if vel is not None else None):
                origins = centres[0] if centres.strides[0] == 0 else centres[inside]  # one centre: global
                hidden[inside] = self.renderer.occluded(origins, targets[inside], OCCLUSION_REL_EPS)
        code[self.mask] = _codes(inside, hidden)
        return flow.reshape(H, W, 2), code.reshape(H, W), info


# -- an ideal camera's flow on Dr.Jit ---------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DevicePoints:
    """The chief rays' surface points kept on the device (:func:`device_points`): ``points`` a
    float64 ``mi.Point3d`` (world, m) per pixel, row-major, NaN where ``hit`` (``mi.Bool``) is
    False; ``shape`` (H, W)."""

    points: Any
    hit: Any
    shape: tuple[int, int]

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


def device_points(renderer, camera) -> DevicePoints:
    """The chief rays' surface points of ``camera``'s frame on the device (:func:`on_device`
    holds): each ray from the pose of its pixel's time (:func:`chief_camera`,
    :func:`chief_line_poses`), as the ``ray_point`` plane has them."""
    points, hit = renderer.chief_ray_points(chief_camera(camera), chief_line_poses(camera))
    return DevicePoints(points, hit, (camera.height, camera.width))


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

    def __init__(self, scene, renderer, camera, surface: DevicePoints, velocities, K):
        import drjit as dr
        import mitsuba as mi

        self.vel: Any = None  # mi.Vector3d m/s per pixel
        if velocities is not None:
            self.vel = mi.Vector3d(*(mi.Float64(np.ascontiguousarray(velocities[..., k].ravel())) for k in range(3)))
        self.t_here = reference_pose(camera)[0]  # moving objects: a global shutter's reference time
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
        if self.vel is not None and _rolling(other):  # check_flow refuses it, as reproject does
            raise ValueError("flow: moving objects under a rolling shutter")
        t_ref = reference_pose(other)[0]
        targets = self.points.points
        if self.vel is not None:
            targets = targets + self.vel * dr.opaque(mi.Float64, t_ref - self.t_here)
        u, v, centres, info = reproject_device(targets, other, self.K)
        inside = (u >= -0.5) & (u <= W - 0.5) & (v >= -0.5) & (v <= H - 0.5)  # NaN compares False
        hit = self.points.hit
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


def _rolling_fixed_point(mi, points, u, v, rows, other, K) -> tuple[Any, Any, Any, dict]:
    """The rolling fixed point of :func:`reproject` from p' = (u, v) at the reference pose, each
    point stepping in a loop of its own (one kernel for all) until its step moves it by less than
    :data:`ROLLING_TOLERANCE_PX` or is NaN, at most :data:`ROLLING_ITERATIONS` steps: the points
    and steps of the numpy loop over the points still moving. ``rows``: :func:`_line_rows`.
    Returns (u, v, the line of the last step's pose, info), info's steps and move evaluated."""
    import drjit as dr

    lines = len(rows)
    table = [mi.Float64(np.ascontiguousarray(column)) for column in rows.T]
    direction, W, H = other.shutter.direction, other.width, other.height

    def moving(u, v, line, steps, last, going):
        return going

    def step(u, v, line, steps, last, going):
        line = _lines(u, v, direction, W, H)
        line = dr.clip(dr.select(dr.isfinite(line), line, 0.5 * (lines - 1)), 0.0, lines - 1.0)
        nu, nv = _pinhole_device(K, _camera_at_line(mi, table, line, points))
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
