"""``lenssim.fit``: the camera parameters that make a scene's frame match a target image.

Levenberg–Marquardt on the image residual (frame − target, every pixel and channel), the scene's
ideal render held (rendered once, :func:`lenssim.frame.grad.prepare`): each step takes the
frame's Jacobian with respect to the parameters by forward-mode AD through the warp (one pass per
parameter, :func:`lenssim.lens.warp_ad.warp_ad`), solves (JᵀJ + λ·diag JᵀJ)·δ = −Jᵀr, and keeps
δ when the loss falls (λ shrinks) or retries with a larger λ (also when δ leaves the scene
schema's bounds, each trial loaded as a scene, or gives a warp the lens stage cannot make: a
lens that folds the image, checked for a step about to be taken). The l1 and ssim losses take
the same steps on the residual weighted by 1/|r| (iteratively reweighted least squares: the
weighted sum of squares is Σ |r| where the step starts; ssim's r = 1 − S, :mod:`lenssim.frame.ssim`).
Detected corners (:mod:`lenssim.frame.corners`) add their reprojection residuals over σ, the
photometric objective then taken in units of its mean per value at each level's start (for l2:
each residual over its RMS). Coarse to fine: frame and
target averaged over 8 × 8, 4 × 4, 2 × 2 and 1 × 1 pixel blocks in turn (:data:`LEVELS`), so that a start
several pixels off finds the basin that a checkerboard's edges give only within about a pixel at
full resolution.

The parameters are those :mod:`lenssim.frame.grad` differentiates: the intrinsics, the OpenCV
or OpenCV-fisheye coefficients, the Lensfun pa vignetting, the pose and the thin lens's focus
distance and f-number, and a [sensor]'s gain, black level and exposure (the frame then the
sensor's expected raw DN, :mod:`lenssim.sensor.expectation`). With the pose, an accepted step is followed by a
new render at the values so far (the scene moved there, :func:`lenssim.frame.grad.scene_at`, its
pose's move set back to 0) once the camera has moved by :data:`REFRESH_PX` from the held render's
pose: the held render's view from a moved camera holds for moves of a few pixels
(:mod:`lenssim.lens.warp_ad`); and once the finest level ends more than :data:`POLISH_PX` from
the held render's pose, it renders there and runs the finest level once more. The fitted pose is
the move from the scene's own.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from lenssim.base.errors import ConfigError
from lenssim.camera.pose_delta import move_between
from lenssim.frame import ssim
from lenssim.frame.corners import Corners, reprojection
from lenssim.frame.grad import (
    Prepared,
    check_target,
    image_of,
    moves_focus,
    moves_pose,
    names_for,
    prepare,
    scene_at,
    variables_of,
    warp_stage,
    warped,
)
from lenssim.lens.warp_ad import POSE

#: The coarse-to-fine block sizes, and the most steps at each.
LEVELS = (8, 4, 2, 1)
STEPS_PER_LEVEL = 12
#: The losses :func:`fit` minimises.
FIT_LOSSES = ("l2", "l1", "ssim")
#: λ at each level's start (Marquardt's scaling: λ·diag JᵀJ).
START_DAMPING = 1e-3
#: A pose fit renders again once the camera has moved this far (px, :func:`_moved_px`) from the
#: held render's pose.
REFRESH_PX = 1.0
#: ... and once more at the finest level when, at its end, the camera has moved by more than this
#: (px) from the held render's pose (the held render's view is first-order in the move).
POLISH_PX = 0.02


@dataclasses.dataclass
class FitResult:
    """values: parameter name → fitted value; start: the values it started from; history: one row
    per accepted or tried step (level's block size, loss at that level, λ); before, after: the
    frames (H, W, C) float32 at the start and at the fitted values; rms: the residual's RMS at
    full resolution after."""

    values: dict[str, float]
    start: dict[str, float]
    history: list[tuple[int, float, float]]
    before: np.ndarray
    after: np.ndarray
    rms: float


def _pool(image: np.ndarray, block: int) -> np.ndarray:
    """(H, W, C) averaged over block × block pixels (the frame cropped to whole blocks)."""
    if block == 1:
        return image
    h, w = image.shape[0] // block, image.shape[1] // block
    return image[: h * block, : w * block].reshape(h, block, w, block, -1).mean(axis=(1, 3))


def frame_and_jacobian(prepared: Prepared, values: dict[str, float], names: Sequence[str]) -> tuple[np.ndarray, list]:
    """The frame (H, W, C) float64 at ``values`` and ∂frame/∂parameter (one (H, W, C) array per name),
    by forward-mode AD (one pass per parameter)."""
    import drjit as dr

    columns = []
    frame = None
    for name in names:
        variables = variables_of(prepared, values, names)
        dr.enable_grad(variables[name])
        dr.set_grad(variables[name], 1.0)
        channels = warped(prepared, variables)
        dr.forward_to(*channels)
        columns.append(image_of(prepared, [dr.grad(c) for c in channels], np.float64))
        if frame is None:
            frame = image_of(prepared, channels, np.float64)
    assert frame is not None  # names is not empty
    return frame, columns


def _moved_px(prepared: Prepared, values: dict[str, float]) -> float:
    """How far (px) the pose's move in ``values`` shifts the image at most, to first order:
    fx·(|ω| + |v|/z), z the nearest surface's depth in the held render (ω and v: the move's
    rotation, rad, and translation, m)."""
    omega = math.sqrt(sum(values[name] ** 2 for name in POSE[:3]))
    shift = math.sqrt(sum(values[name] ** 2 for name in POSE[3:]))
    return float(values["camera.fx_px"]) * (omega + shift / prepared.nearest_depth_m)


def _allowed(scene, values: dict[str, float], warps: dict | None = None) -> bool:
    """Whether ``scene`` with ``values`` is a valid scene: its keys within the schema's bounds
    (:func:`lenssim.frame.grad.scene_at` loads it); with ``warps`` (a dict the fit keeps: the lens
    and K already checked → the answer) also one whose warp the lens stage can make (its lens does
    not fold the image, its overscanned ideal render within bounds: the stage's own checks,
    0.1–0.2 s, so made only for a step about to be taken, and once for each lens and K)."""
    try:
        moved = scene_at(scene, values)
        if warps is not None:
            camera, lens = moved.camera, moved.lens
            key = (tuple(camera.K.ravel()), None if lens is None else (lens.distortion.model, lens.distortion.coeffs))
            if key not in warps:
                try:
                    warp_stage(moved)
                    warps[key] = True
                except ConfigError:
                    warps[key] = False
            return warps[key]
    except ConfigError:
        return False
    return True


def _objective(residual: np.ndarray, loss: str) -> float:
    """Σ r² (``"l2"``) or Σ |r| (``"l1"``; ``"ssim"``: r = 1 − S, so Σ (1 − S)) of a residual."""
    return float(residual @ residual) if loss == "l2" else float(np.abs(residual).sum())


@dataclasses.dataclass
class _Level:
    """One coarse-to-fine level: its block size, the target averaged over its blocks, the loss and,
    for ``"ssim"``, the target's data range (of the full-resolution target, at every level)."""

    block: int
    goal: np.ndarray
    loss: str
    data_range: float

    def residual(self, frame: np.ndarray) -> tuple[np.ndarray, object]:
        """(r, the SSIM map or None) of ``frame`` at this level: the pooled difference, or 1 − S."""
        pooled = _pool(frame, self.block)
        if self.loss != "ssim":
            return (pooled - self.goal).ravel(), None
        m = ssim.ssim_map(pooled, self.goal, self.data_range)
        return (1.0 - m.value).ravel(), m

    def jacobian(self, frame: np.ndarray, columns: list, m) -> np.ndarray:
        """∂r/∂parameter (one column per ∂frame/∂parameter of ``columns``) at ``frame``."""
        pooled = [_pool(c, self.block) for c in columns]
        if self.loss != "ssim":
            return np.stack([c.ravel() for c in pooled], -1)
        frame_pooled = _pool(frame, self.block)
        return np.stack([-ssim.ssim_change(m, frame_pooled, c).ravel() for c in pooled], -1)


def _levels(target: np.ndarray, loss: str) -> list[_Level]:
    """:data:`LEVELS` for ``target``; for ``"ssim"`` only those whose pooled image holds the SSIM's
    window with room to spare (a border of :data:`lenssim.frame.ssim.RADIUS_PX` each side)."""
    data_range = float(target.max() - target.min()) or 1.0
    out = []
    for block in LEVELS:
        goal = _pool(target, block)
        if loss == "ssim" and min(goal.shape[:2]) <= 4 * ssim.RADIUS_PX and block > 1:
            continue
        out.append(_Level(block, goal, loss, data_range))
    return out


def _root_weights(residual: np.ndarray, loss: str) -> np.ndarray | None:
    """√w of the weighted least squares whose step is the objective's (iteratively reweighted: for
    l1 and ssim, w = 1/max(|r|, ε), so Σ w·r² = Σ |r| at r; ε = 1e-6 of the largest |r|); None for l2."""
    if loss == "l2":
        return None
    a = np.abs(residual)
    return 1.0 / np.sqrt(np.maximum(a, 1e-6 * max(float(a.max()), 1e-30)))


def _corner_terms(corners: Corners | None, scene, model: str, values, names, refuse: bool = False):
    """The corners' (residual (2N,), Jacobian (2N, P)) at ``values`` (:func:`lenssim.frame.corners.reprojection`;
    empty without corners); with ``refuse``, None where a corner has no image (a step refused)."""
    if corners is None:
        return np.zeros(0), np.zeros((0, len(names)))
    try:
        return reprojection(corners, scene, model, values, names)
    except ValueError:
        if refuse:
            return None
        raise


def fit(
    scene,
    target,
    params: Sequence[str],
    steps_per_level: int = STEPS_PER_LEVEL,
    loss: str = "l2",
    corners: Corners | None = None,
) -> FitResult:
    """Fit ``params`` (scene keys, :func:`lenssim.frame.grad.parameter_names`) of ``scene`` so that its
    frame matches ``target`` ((H, W, C), the frame's size), minimising the ``loss`` ("l2": the sum of
    squared differences; "l1": of absolute differences, robust to pixels the scene does not explain)
    in at most ``steps_per_level`` accepted steps per level; "ssim": 1 − the mean SSIM,
    :mod:`lenssim.frame.ssim`, robust to the target's brightness and contrast). ``corners``
    (:class:`lenssim.frame.corners.Corners`) adds their reprojection error over σ, squared, to
    the photometric objective taken in units of its mean per value at each level's start (the mean
    square for l2, the mean |r| for l1 and ssim)."""
    if loss not in FIT_LOSSES:
        raise ValueError(f"fit: loss must be one of {', '.join(FIT_LOSSES)} (got {loss!r})")
    if steps_per_level < 1:
        raise ValueError(f"fit: the steps per level must be at least 1 (got {steps_per_level})")
    names = names_for(scene, params)
    target = check_target(target, (scene.camera.width, scene.camera.height))  # before the render
    pose, focus = moves_pose(names), moves_focus(names)
    prepared = prepare(scene, pose=pose, focus=focus)
    target = check_target(target, prepared.size, prepared.channels)
    if corners is not None and focus:
        raise ValueError("corners: their projection does not follow the focus (fit the focus without corners)")
    values = dict(prepared.values)
    start = {name: values[name] for name in names}
    history: list[tuple[int, float, float]] = []
    before, _ = frame_and_jacobian(prepared, values, names[:1])
    held = scene
    warps: dict = {}  # (K, lens) → whether the lens stage can warp it (_allowed)
    corner_r, corner_J = _corner_terms(corners, held, prepared.model, values, names)
    levels = _levels(target, loss)
    polish = len(levels)  # the index of the finest level once more, when it is appended
    for index, level in enumerate(levels):
        if index == polish:  # the polish: render where the camera is now
            held = scene_at(held, {name: values[name] for name in names})
            prepared = prepare(held, pose=True, focus=focus)
            values = dict(prepared.values)
            corner_r, corner_J = _corner_terms(corners, held, prepared.model, values, names)
        block = level.block
        lam = START_DAMPING
        frame, columns = frame_and_jacobian(prepared, values, names)
        residual, m = level.residual(frame)
        # with corners, the photometric term in units of its own mean at the level's start (each
        # pixel then counts as one residual of unit variance, as each corner over its σ)
        scale = max(_objective(residual, loss) / len(residual), 1e-30) if corners is not None else 1.0
        objective = _objective(residual, loss) / scale + float(corner_r @ corner_r)
        for _ in range(steps_per_level):
            J = level.jacobian(frame, columns, m)
            w = _root_weights(residual, loss)
            Jw, rw = (J, residual) if w is None else (J * w[:, None], residual * w)
            Jw, rw = np.vstack([Jw / math.sqrt(scale), corner_J]), np.concatenate([rw / math.sqrt(scale), corner_r])
            JtJ, Jtr = Jw.T @ Jw, Jw.T @ rw
            while True:
                delta = np.linalg.solve(JtJ + lam * np.diag(np.diag(JtJ) + 1e-30), -Jtr)
                trial = dict(values, **{n: values[n] + float(d) for n, d in zip(names, delta, strict=True)})
                t_corners = _corner_terms(corners, held, prepared.model, trial, names, refuse=True)
                trial_values = {name: trial[name] for name in names}
                if t_corners is not None and _allowed(held, trial_values):
                    t_frame, t_columns = frame_and_jacobian(prepared, trial, names)
                    t_residual, t_m = level.residual(t_frame)
                    t_loss = _objective(t_residual, loss) / scale + float(t_corners[0] @ t_corners[0])
                    if t_loss < objective and not _allowed(held, trial_values, warps):
                        t_loss = math.inf  # a lens that folds the image, or an overscan past its bound
                else:  # outside the schema's bounds, a lens that folds the image, a corner lost: refused
                    t_loss = math.inf
                history.append((block, t_loss / len(residual), lam))
                if t_loss < objective or lam > 1e8:
                    break
                lam *= 10.0
            if t_loss >= objective:
                break  # no step lowers the loss at this level
            values, columns, residual, frame, m = trial, t_columns, t_residual, t_frame, t_m
            assert t_corners is not None  # the step was taken
            corner_r, corner_J = t_corners
            if pose and _moved_px(prepared, values) > REFRESH_PX:  # render again where the camera is now
                held = scene_at(held, {name: values[name] for name in names})
                prepared = prepare(held, pose=True, focus=focus)
                values = dict(prepared.values)
                frame, columns = frame_and_jacobian(prepared, values, names)
                residual, m = level.residual(frame)
                corner_r, corner_J = _corner_terms(corners, held, prepared.model, values, names)
                t_loss = _objective(residual, loss) / scale + float(corner_r @ corner_r)
            improvement, objective = objective - t_loss, t_loss
            lam = max(lam / 10.0, 1e-9)
            # (a new render's loss may be above the held one's prediction: its samples are others)
            if 0.0 <= improvement <= 1e-12 * max(abs(objective), 1e-30):
                break
        if index == polish - 1 == len(levels) - 1 and pose and _moved_px(prepared, values) > POLISH_PX:
            levels.append(level)  # the held render's pose is up to REFRESH_PX away: the finest level again
    after, _ = frame_and_jacobian(prepared, values, names[:1])
    rms = float(np.sqrt(np.mean((after - target) ** 2)))
    fitted = {name: values[name] for name in names}
    if pose:  # the move from the scene's own pose to the last held render's, then its own move
        last = scene_at(held, fitted).camera
        total = move_between(scene.camera.rotation, scene.camera.translation, last.rotation, last.translation)
        fitted.update({name: float(d) for name, d in zip(POSE, total, strict=True) if name in fitted})
    return FitResult(fitted, start, history, before.astype(np.float32), after.astype(np.float32), rms)
