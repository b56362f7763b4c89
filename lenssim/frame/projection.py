"""The 2D truth: where world points land in a rendered image, through the camera and the lens model
its truth records (``lenssim.project``)."""

from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from lenssim.camera.equirectangular import rays_from_pixels
from lenssim.camera.model import Camera, camera_from_truth
from lenssim.lens.config import lens_from_truth
from lenssim.lens.warp import project_points, unproject_pixels
from lenssim.lenssystem.image_points import CHANNELS, image_points
from lenssim.lenssystem.truth import setup_from_truth

#: ``detail=True``'s image points: ``{"R" | "G" | "B": {"wavelength_nm", "chief_px", "centroid_px"}}``
ChannelPoints = dict[str, dict[str, Any]]


@overload
def project_truth(
    points_world: ArrayLike,
    truth: dict[str, Any] | Camera,
    channel: int | str | None = None,
    detail: Literal[False] = False,
) -> np.ndarray: ...
@overload
def project_truth(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, *, detail: Literal[True]
) -> ChannelPoints: ...
@overload
def project_truth(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints: ...
def project_truth(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints:
    """Pixel positions (N, 2), OpenCV convention, of world points (N, 3) in metres (see
    :func:`project_instant`). A truth of a moving camera with a rolling shutter (its
    ``exposure`` entry) gives each point's image in the line that saw it:
    :func:`project_rolling`."""
    if isinstance(truth, dict) and _rolling_exposure(truth) is not None:
        return project_rolling(points_world, truth, channel, detail)
    return project_instant(points_world, truth, channel, detail)


def _rolling_exposure(truth: dict[str, Any]) -> dict[str, Any] | None:
    exposure = truth.get("exposure")
    if isinstance(exposure, dict) and exposure.get("moving") and exposure.get("shutter", {}).get("type") == "rolling":
        return exposure
    return None


def _line_coordinate(uv: np.ndarray, direction: str, width: int, height: int) -> np.ndarray:
    """The continuous readout line (0 = read first) of pixel coordinates (N, 2)."""
    u, v = uv[:, 0], uv[:, 1]
    return {"top_to_bottom": v, "bottom_to_top": height - 1 - v, "left_to_right": u, "right_to_left": width - 1 - u}[
        direction
    ]


def _poses_at_lines(exposure: dict[str, Any], lines: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(R (N, 3, 3), t (N, 3)) world → camera at continuous readout lines (the truth's per-line
    poses, interpolated: slerp in rotation, linear in the camera centre)."""
    from scipy.spatial.transform import Rotation, Slerp

    R = np.asarray(exposure["R"], np.float64)
    t = np.asarray(exposure["t"], np.float64)
    centres = -np.einsum("nji,nj->ni", R, t)
    n = len(R)
    x = np.clip(np.asarray(lines, np.float64), 0.0, n - 1.0)
    slerp = Slerp(np.arange(n, dtype=np.float64), Rotation.from_matrix(R))
    Ri = slerp(x).as_matrix()
    i = np.minimum(np.floor(x).astype(int), n - 2) if n > 1 else np.zeros(len(x), int)
    a = (x - i)[:, None]
    c = centres[i] + a * (centres[np.minimum(i + 1, n - 1)] - centres[i])
    return Ri, -np.einsum("nij,nj->ni", Ri, c)


@overload
def project_rolling(
    points_world: ArrayLike,
    truth: dict[str, Any],
    channel: int | str | None = None,
    detail: Literal[False] = False,
    iterations: int = 50,
    tolerance_px: float = 1e-9,
) -> np.ndarray: ...
@overload
def project_rolling(
    points_world: ArrayLike,
    truth: dict[str, Any],
    channel: int | str | None = None,
    *,
    detail: Literal[True],
    iterations: int = 50,
    tolerance_px: float = 1e-9,
) -> ChannelPoints: ...
@overload
def project_rolling(
    points_world: ArrayLike,
    truth: dict[str, Any],
    channel: int | str | None = None,
    detail: bool = False,
    iterations: int = 50,
    tolerance_px: float = 1e-9,
) -> np.ndarray | ChannelPoints: ...
def project_rolling(
    points_world: ArrayLike,
    truth: dict[str, Any],
    channel: int | str | None = None,
    detail: bool = False,
    iterations: int = 50,
    tolerance_px: float = 1e-9,
) -> np.ndarray | ChannelPoints:
    """The rolling-shutter image of world points: v = proj(X, pose(t(v))), solved by fixed-point
    iteration from the reference pose: each point is projected with the pose of the readout line
    it lands on, until the pixel moves by less than ``tolerance_px``. Lines are continuous here
    (the pose between two lines' mid-exposures is interpolated), so a sub-pixel corner gets the
    time of its own position; a rendered row integrates its one line's window, which differs by
    less than half a line delay of motion. Converges when the image moves by less than one line
    per line delay (any motion slower than the readout sweeps the sensor)."""
    exposure = _rolling_exposure(truth)
    assert exposure is not None, "a truth of a moving camera with a rolling shutter"
    shutter = exposure["shutter"]
    cam = truth["camera"]
    width, height = int(cam["image_size"][0]), int(cam["image_size"][1])
    points = np.asarray(points_world, np.float64).reshape(-1, 3)
    still = dict(truth, camera=dict(cam, R=np.eye(3).tolist(), t=[0.0, 0.0, 0.0]))
    still.pop("exposure", None)
    uv = project_instant(points, truth, channel)
    for _ in range(iterations):
        R, t = _poses_at_lines(exposure, _line_coordinate(uv, shutter["direction"], width, height))
        points_cam = np.einsum("nij,nj->ni", R, points) + t
        new = project_instant(points_cam, still, channel)
        done = np.nanmax(np.abs(new - uv)) < tolerance_px if np.isfinite(new).any() else True
        uv = new
        if done:
            break
    if not detail:
        return uv
    R, t = _poses_at_lines(exposure, _line_coordinate(uv, shutter["direction"], width, height))
    return project_instant(np.einsum("nij,nj->ni", R, points) + t, still, channel, detail=True)


@overload
def project_instant(
    points_world: ArrayLike,
    truth: dict[str, Any] | Camera,
    channel: int | str | None = None,
    detail: Literal[False] = False,
) -> np.ndarray: ...
@overload
def project_instant(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, *, detail: Literal[True]
) -> ChannelPoints: ...
@overload
def project_instant(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints: ...
def project_instant(
    points_world: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, detail: bool = False
) -> np.ndarray | ChannelPoints:
    """Pixel positions (N, 2), OpenCV convention, of world points (N, 3) in metres.

    ``truth`` is a render's ground-truth dict (the ``.json``), its ``camera`` block, or a
    :class:`Camera`. When the truth carries a lens model, the positions include its
    distortion (and, for ``channel`` = 0/1/2 or "R"/"G"/"B", that channel's lateral
    chromatic aberration); otherwise they are the ideal projection ``P·X``.

    A lens system (``camera.model = "lens"``: the truth's ``lens.system``, or a Camera with its
    ``lens_system``) gives the hit of each point's chief ray at ``channel``'s wavelength (G when
    None), the real ray through the stop's centre, traced through the prescription to the
    focused sensor (:mod:`lenssim.lenssystem.image_points`); NaN rows for points behind or
    inside the lens or whose chief ray is blocked.

    The equirectangular camera (no K: ``camera.equirectangular`` in the truth) maps each point's
    direction from the camera centre to its longitude and latitude
    (:func:`lenssim.camera.equirectangular.pixels_from_rays`); NaN rows for points outside its
    window.

    ``detail=True`` returns per channel both image points: ``{"R" | "G" | "B": {"wavelength_nm",
    "chief_px": (N, 2), "centroid_px": (N, 2)}}``, the centroid being that of the point's spot
    (the rays from it that pass the lens, flux-weighted). The other models have no spot: their
    ``centroid_px`` is their projection (the thin lens's blur disk is centred on it), and
    ``wavelength_nm`` is None.
    """
    system, camera = _lens_system(truth)
    if system is not None:
        assert camera is not None  # _lens_system gives both or neither

        names = CHANNELS if detail else ("RGB"[_channel_index(channel)],)
        points_cam = camera.to_camera(points_world)
        pp = (float(camera.K[0, 2]), float(camera.K[1, 2]))
        out = image_points(system, points_cam, pp, camera.pixel_pitch_m, names, spots=detail)
        return out if detail else out[names[0]]["chief_px"]
    if detail:
        out = {}
        for i, name in enumerate("RGB"):
            uv = project_instant(points_world, truth, channel=i)
            out[name] = {"wavelength_nm": None, "chief_px": uv, "centroid_px": uv.copy()}
        return out
    if isinstance(truth, Camera):
        return truth.project(points_world)
    camera = camera_from_truth(truth)
    lens_truth = truth.get("lens") if isinstance(truth, dict) else None
    if lens_truth:
        lens = lens_from_truth(lens_truth)
        index = _channel_index(channel)
        return project_points(camera.to_camera(points_world), camera.K, (camera.width, camera.height), lens, index)
    return camera.project(points_world)


def unproject_truth(
    pixels: ArrayLike, truth: dict[str, Any] | Camera, channel: int | str | None = None, frame: str = "world"
) -> np.ndarray:
    """Unit ray directions (N, 3) of pixel positions (N, 2) (OpenCV convention): the inverse of
    :func:`project_instant` through the camera and the lens model its truth records (that
    channel's lateral CA; G when None), in the world frame (``frame="world"``: from the camera
    centre, d_world = Rᵀ·d_camera) or the camera frame (``"camera"``: x right, y down, z forward).
    A pixel outside a wide-angle lens's image circle (or its field) has no ray: a NaN row.
    Perspective and equirectangular cameras only (an affine camera's rays are parallel; a lens
    system's truth is projected by :func:`project_instant`, not inverted here). Equirectangular:
    :func:`lenssim.camera.equirectangular.rays_from_pixels`, NaN rows for pixels outside the image
    ([−½, W − ½] × [−½, H − ½])."""
    if frame not in ("world", "camera"):
        raise ValueError(f"frame must be 'world' or 'camera' (got {frame!r})")
    if _lens_system(truth)[0] is not None:
        raise ValueError("unproject: a lens system's pixels are not inverted here (use lenssim.project)")
    camera = truth if isinstance(truth, Camera) else camera_from_truth(truth)
    if camera.is_equirectangular:
        rays = rays_from_pixels(pixels, (camera.width, camera.height), *camera.sphere_window)
        return rays if frame == "camera" else rays @ np.asarray(camera.rotation, np.float64)
    if camera.is_affine:
        raise ValueError(f"unproject needs a perspective camera (model is {camera.model!r})")
    uv = np.asarray(pixels, np.float64).reshape(-1, 2)
    lens_truth = truth.get("lens") if isinstance(truth, dict) else None
    size = (camera.width, camera.height)
    if lens_truth:
        rays = unproject_pixels(uv, camera.K, size, lens_from_truth(lens_truth), _channel_index(channel))
    else:
        homogeneous = np.concatenate([uv, np.ones((len(uv), 1))], axis=1)
        rays = homogeneous @ np.linalg.inv(np.asarray(camera.K, np.float64)).T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return rays if frame == "camera" else rays @ np.asarray(camera.rotation, np.float64)


def _lens_system(truth: dict[str, Any] | Camera) -> tuple[Any, Camera] | tuple[None, None]:
    """(the lens system set-up, the Camera) of a truth / Camera with a lens system; (None, None)
    otherwise (a truth's set-up rebuilt from its ``lens.system``: prescription and state)."""
    if isinstance(truth, Camera):
        lens = getattr(truth, "lens_system", None)
        return (lens, truth) if lens is not None else (None, None)
    if not isinstance(truth, dict):
        return None, None
    system = (truth.get("lens") or {}).get("system") if isinstance(truth.get("lens"), dict) else None
    if not system:
        return None, None

    camera = camera_from_truth(truth)
    if camera.pixel_pitch_m is None:
        raise ValueError("a lens-system truth needs camera.physical.pixel_pitch_m")
    return setup_from_truth(system), camera


def _channel_index(channel: int | str | None) -> int:
    """0/1/2 or "R"/"G"/"B" → channel index; None → green (1), the reference channel."""
    if channel is None:
        return 1
    if isinstance(channel, str):
        return "RGB".index(channel.upper())
    return int(channel)
