"""``lenssim.grad``: the loss of a frame against a target image and its gradient with respect to the
camera's intrinsics, its OpenCV (or fisheye) distortion coefficients and its Lensfun pa vignetting
(issue 27, its first parts).

The frame is the lens stage's image (radiance; with a [sensor] see below) of a pinhole-type scene in the
warp mode: the scene's own ideal render (the :class:`lenssim.lens.stages.LensWarp` stage's
overscanned camera, spp and seed; a scene without distortion gets the warp of a zero OpenCV
model, which is the identity), then :func:`lenssim.lens.warp_ad.warp_ad`, the warp and the
vignetting (natural cos⁴ where the scene has it, optical pa) on Dr.Jit's AD arrays with the
parameters as variables; ``drjit.backward`` gives the gradient. The ideal render
is held fixed: the parameters move where the output pixels look in it. So the forward image is
the frame ``lenssim.render(scene, stages=["lens_warp"])`` makes, bit for bit, and the gradient
is that of the piecewise-bilinear resampling (checked against central finite differences,
``tests/core/test_grad.py``).

The pose (:data:`lenssim.lens.warp_ad.POSE`) moves the camera away from the held render's
(the held render seen from the moved camera, :func:`held_surface`); the thin lens's focus
distance and f-number (:data:`FOCUS`) blur a held pinhole render over the aperture
(:mod:`lenssim.lens.defocus_ad`). A scene with a [sensor] has the sensor's expected raw DN as
its frame (:mod:`lenssim.sensor.expectation`: the noise averaged, the fixed patterns held), and
its gain, black level and exposure (:data:`lenssim.sensor.expectation.PARAMETERS`) are
parameters too. Not here yet (issue 27): gradients through Mitsuba's render itself (its
projective integrators), mechanical vignetting, lateral colour and the diffraction.
:mod:`lenssim.frame.fit` fits the parameters to an image.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from lenssim.base.errors import UserError
from lenssim.base.stage import FrameContext, RenderRequest
from lenssim.lens import defocus_ad, warp_ad
from lenssim.lens.distortion import MODELS, Distortion
from lenssim.lens.stages import LensWarp, overscan_cached
from lenssim.rendering.renderer import Renderer
from lenssim.sensor import expectation

#: The thin lens's parameters its defocus is differentiated in (:mod:`lenssim.lens.defocus_ad`).
FOCUS = ("camera.focus_distance_m", "camera.f_number")
#: The losses by name: the mean over pixels and channels of the squared ("l2") or absolute ("l1")
#: difference, or 1 − the mean SSIM ("ssim", :mod:`lenssim.frame.ssim`).
LOSSES = ("l2", "l1", "ssim")


@dataclasses.dataclass
class GradResult:
    """loss: the loss at the scene's parameters; gradient: parameter name → ∂loss/∂parameter (per
    the parameter's unit: px for K, 1 for the coefficients); image: the frame (H, W, C) float32."""

    loss: float
    gradient: dict[str, float]
    image: np.ndarray


def parameter_names(params: Sequence[str], model: str = "opencv", sensor: bool = False) -> list[str]:
    """The scalar parameters ``params`` names (``camera.principal_point_px`` is its two components),
    each one of :func:`lenssim.lens.warp_ad.parameters` of the distortion ``model``, :data:`FOCUS`,
    or with a ``sensor`` :data:`lenssim.sensor.expectation.PARAMETERS`; a ValueError names any other."""
    allowed = warp_ad.parameters(model) + FOCUS + (expectation.PARAMETERS if sensor else ())
    out: list[str] = []
    for name in params:
        names = {"camera.principal_point_px": [f"{name}.0", f"{name}.1"], "camera.pose": list(warp_ad.POSE)}.get(
            name, [name]
        )
        for n in names:
            if n in expectation.PARAMETERS and not sensor:
                raise ValueError(f"grad: {n!r} needs a [sensor] in the scene (the frame is then its raw DN)")
            if n not in allowed:
                raise ValueError(f"grad: {name!r} is not differentiable here (yet); allowed: {', '.join(allowed)}")
            if n not in out:
                out.append(n)
    return out


def moves_pose(names: Sequence[str]) -> bool:
    """Whether the parameters ``names`` include the pose's move."""
    return any(name in warp_ad.POSE for name in names)


def moves_focus(names: Sequence[str]) -> bool:
    """Whether the parameters ``names`` include the thin lens's focus distance or f-number."""
    return any(name in FOCUS for name in names)


def model_of(scene) -> str:
    """The distortion model ``scene`` is differentiated through: "fisheye" for the OpenCV fisheye,
    else "opencv" (a scene without distortion too: the zero model)."""
    lens = scene.lens
    return "fisheye" if lens is not None and lens.distortion.model == "fisheye" else "opencv"


def warp_stage(scene) -> LensWarp:
    """The scene's warp stage, or for a scene without distortion the warp of a zero OpenCV model."""
    camera, lens = scene.camera, scene.lens
    if not camera.is_perspective or camera.model not in ("pinhole", "thinlens") or camera.lens_system is not None:
        raise UserError(f"{scene.source}: grad needs a pinhole or thin-lens camera (model is {camera.model!r})")
    if camera.K[0, 1] != 0.0:
        raise UserError(f"{scene.source}: grad needs a K without skew")
    if lens is not None and (
        lens.mode != "warp"
        or lens.distortion.model not in ("opencv", "fisheye", "none")
        or not (lens.tca is None or lens.tca.is_identity)
        or lens.mechanical is not None
        or lens.axial is not None
        or scene.diffraction is not None
    ):
        raise UserError(
            f"{scene.source}: grad differentiates the OpenCV or OpenCV-fisheye warp and natural or optical "
            "vignetting (lens.mode = 'warp'; no chromatic aberration, mechanical vignetting or diffraction yet)"
        )
    stage = LensWarp.from_scene(scene)
    if stage is not None:
        return stage
    from lenssim.lens.config import LensConfig

    flat = LensConfig(distortion=Distortion("opencv", (0.0,) * len(MODELS["opencv"])))
    K_ideal, size_ideal = overscan_cached(camera.K, (camera.width, camera.height), flat, scene.source)
    return LensWarp(flat, K_ideal, size_ideal, max(1, int(round(scene.render.spp / flat.supersample**2))))


def _values(scene, stage: LensWarp) -> dict[str, float]:
    K = scene.camera.K
    out = {
        "camera.fx_px": float(K[0, 0]),
        "camera.fy_px": float(K[1, 1]),
        "camera.principal_point_px.0": float(K[0, 2]),
        "camera.principal_point_px.1": float(K[1, 2]),
    }
    dist = stage.lens.distortion
    model = "fisheye" if dist.model == "fisheye" else "opencv"
    coeffs = dist.coeffs if dist.model == model else (0.0,) * len(MODELS[model])
    out.update({f"lens.distortion.{n}": float(c) for n, c in zip(MODELS[model], coeffs, strict=True)})
    optical = stage.lens.optical or (0.0, 0.0, 0.0)
    out.update({name: float(c) for name, c in zip(warp_ad.VIGNETTING, optical, strict=True)})
    out.update(dict.fromkeys(warp_ad.POSE, 0.0))  # a move away from the scene's pose
    camera = scene.camera
    if camera.model == "thinlens":
        out.update(
            {"camera.focus_distance_m": float(camera.focus_distance_m), "camera.f_number": float(camera.f_number)}
        )
    cfg = scene.sensor
    if cfg is not None:
        out.update(
            {
                "sensor.gain_dn_per_e": float(cfg.gain_dn_per_e),
                "sensor.black_level_dn": float(cfg.black_level_dn),
                "sensor.exposure_ms": float(cfg.exposure_s) * 1e3,
            }
        )
    return out


def names_for(scene, params: Sequence[str]) -> list[str]:
    """:func:`parameter_names` of ``params`` for ``scene`` (its distortion model, its sensor); a
    ValueError for what the scene's frame does not differentiate: the focus with a [sensor] (the
    camera equation's N²(1 + m)² is held at the scene's), the sensor's exposure where the frame's
    is the shutter's."""
    names = parameter_names(params, model_of(scene), scene.sensor is not None)
    if scene.sensor is not None and moves_focus(names):
        raise ValueError(
            f"grad: {', '.join(FOCUS)} with a [sensor] are not differentiable yet (its irradiance is held)"
        )
    if "sensor.exposure_ms" in names and scene.camera.shutter is not None:
        raise ValueError("grad: the exposure of a frame with a [camera.shutter] is camera.shutter.exposure_ms, held")
    return names


@dataclasses.dataclass
class Prepared:
    """A scene made ready for gradients: its warp stage, the ideal render (held), the parameters'
    values at the scene, and the AD array namespace."""

    stage: LensWarp
    ideal: np.ndarray
    values: dict[str, float]
    xp: Any
    size: tuple[int, int]
    model: str = "opencv"
    held_surface: tuple[np.ndarray, np.ndarray] | None = None
    #: with the defocus differentiated: the ideal camera's depth (W_i·H_i, m; NaN: nothing) and
    #: its fx (px), the ideal render then a pinhole's (the aperture closed)
    held_depth: np.ndarray | None = None
    fx_ideal: float = 0.0
    focal_length_m: float = 0.0
    #: a thin lens whose K follows from its focal length and pixel pitch: (pitch x, pitch y) m, so
    #: that fx, fy = z'/pitch follow the focus distance (z' = f·z_f/(z_f − f): focus breathing)
    breathing_pitch: tuple[float, float] | None = None
    #: a scene with a [sensor]: what of its frame the parameters do not move (the frame is then
    #: the sensor's expected raw DN, :mod:`lenssim.sensor.expectation`)
    sensor: expectation.HeldSensor | None = None

    @property
    def channels(self) -> int:
        """The frame's channels: the held render's, or the sensor's output colours."""
        return self.ideal.shape[2] if self.sensor is None else self.sensor.colours

    @property
    def natural(self) -> bool:
        """The scene's lens has natural (cos⁴) vignetting."""
        return bool(self.stage.lens.natural)

    @functools.cached_property
    def ideal_flat(self) -> Any:
        """The held render on the device (H_i·W_i·C floats, row major, channel minor), copied there
        once for every evaluation of a fit."""
        return self.xp.mod.Float(np.ascontiguousarray(self.ideal, np.float32).ravel())

    @functools.cached_property
    def nearest_depth_m(self) -> float:
        """The depth (m) of the nearest surface the held surface has (inf: none, or no surface held)."""
        if self.held_surface is None:
            return float("inf")
        z = self.held_surface[0][:, 2]
        z = z[np.isfinite(z) & (z > 0)]
        return float(z.min()) if len(z) else float("inf")


def prepare(scene, renderer: Renderer | None = None, pose: bool = False, focus: bool = False) -> Prepared:
    """Render ``scene``'s ideal image once (:func:`warp_stage`'s overscanned camera, the scene's spp
    and seed) for :func:`loss_and_gradient`; with ``pose``, also the surface each output pixel's
    chief ray meets (:func:`held_surface`), for ``camera.pose``; with ``focus``, the ideal render
    with the thin lens's aperture closed and its depth (:data:`FOCUS`)."""
    from lenssim.frame.pipeline import render_request
    from lenssim.lens.warp import _pick_backend

    camera = scene.camera
    stage = warp_stage(scene)
    if renderer is None:
        renderer = Renderer(scene)
    request = RenderRequest(camera=camera, spp=scene.render.spp, seed=scene.render.seed)
    ctx = FrameContext(scene=scene, renderer=renderer, camera=camera, request=request, seed=scene.render.seed)
    stage.plan(request, ctx)
    depth = None
    if focus:
        check_defocus(scene)
        request.set_frame(dataclasses.replace(request.frame, aperture_diameter_m=0.0))  # a pinhole
        depth = _ideal_depth(renderer, request.camera)
    ideal, _ = render_request(renderer, scene, request)
    return Prepared(
        stage,
        np.asarray(ideal, np.float32),
        _values(scene, stage),
        warp_ad.ad_math(_pick_backend(None, None)),
        (camera.width, camera.height),
        model_of(scene),
        held_surface(scene, stage, renderer) if pose else None,
        depth,
        float(request.camera.K[0, 0]),
        float(camera.focal_length_m or 0.0),
        _breathing_pitch(scene) if focus else None,
        _held_sensor(scene, ideal.shape[2]),
    )


def _held_sensor(scene, n_channels: int) -> expectation.HeldSensor | None:
    """The scene's sensor held for its frame (:func:`lenssim.sensor.expectation.held_sensor`), the
    optics the sensor stage gives it; None without a [sensor]."""
    if scene.sensor is None:
        return None
    from lenssim.sensor.frame_stage import SensorStage

    camera = scene.camera
    SensorStage.from_scene(scene)  # the frame's own checks (an f-number)
    optics = SensorStage.optics(camera, scene)
    return expectation.held_sensor(scene.sensor, optics, (camera.height, camera.width), n_channels)


def _breathing_pitch(scene) -> tuple[float, float] | None:
    """(pitch x, pitch y) m of a thin lens whose fx, fy are z'/pitch (K not given directly: it
    breathes with the focus distance), else None."""
    camera = scene.camera
    if scene.raw.get("camera", {}).get("fx_px") is not None or camera.pixel_pitch_m is None:
        return None
    return float(camera.pixel_pitch_m[0]), float(camera.pixel_pitch_m[1])


def check_defocus(scene) -> None:
    """A ValueError unless ``scene``'s camera is a thin lens with a round aperture."""
    camera = scene.camera
    if camera.model != "thinlens":
        raise ValueError(f"grad: {', '.join(FOCUS)} need a thin lens (the camera model is {camera.model!r})")
    if camera.aperture_blades:
        raise ValueError("grad: the defocus is differentiated for a round aperture (aperture_blades = 0) only")


def _ideal_depth(renderer: Renderer, camera) -> np.ndarray:
    """(W·H,) float64: the depth (m, along the optical axis) each pixel centre of ``camera`` sees,
    NaN for nothing."""
    planes = renderer.chief_ray_planes(camera, None, ("ray_point",))
    points = planes["ray_point"].reshape(-1, 3).astype(np.float64)
    R, t = np.asarray(camera.rotation, np.float64), np.asarray(camera.translation, np.float64)
    return points @ R[2] + t[2]


def held_surface(scene, stage: LensWarp, renderer: Renderer) -> tuple[np.ndarray, np.ndarray]:
    """(points, normals), (W·H, 3) float64 each in the camera's frame (m; unit): the surface whose
    tangent plane each output pixel follows when the pose moves, NaN rows for none (a background
    at infinity).

    That is the nearest of the surfaces that the chief rays (through the stage's lens, green) of
    the pixel and its 8 neighbours first meet (:meth:`Renderer.chief_ray_planes`): an edge where
    a nearer surface hides a farther one (or the background) moves with the nearer one, and
    a pixel beside such an edge, whose footprint in the held render straddles it, moves with it
    too. Elsewhere the 3 × 3 pixels meet one surface, the pixel's own."""
    from lenssim.lens.stages import chief_rays_through

    camera = scene.camera
    W, H = camera.width, camera.height
    rays = chief_rays_through(camera, stage.lens)
    planes = renderer.chief_ray_planes(camera, rays, ("ray_point", "normal"))
    R, t = np.asarray(camera.rotation, np.float64), np.asarray(camera.translation, np.float64)
    points = (planes["ray_point"].reshape(-1, 3).astype(np.float64) @ R.T + t).reshape(H, W, 3)
    normals = (planes["normal"].reshape(-1, 3).astype(np.float64) @ R.T).reshape(H, W, 3)
    distance = np.sqrt(np.einsum("hwi,hwi->hw", points, points))
    distance = np.pad(np.where(np.isfinite(distance), distance, np.inf), 1, constant_values=np.inf)
    rows, cols = np.mgrid[0:H, 0:W]
    best = np.full((H, W), np.inf)
    at_r, at_c = rows.copy(), cols.copy()
    for dr_ in (-1, 0, 1):
        for dc in (-1, 0, 1):
            d = distance[1 + dr_ : 1 + dr_ + H, 1 + dc : 1 + dc + W]
            nearer = d < best
            best = np.where(nearer, d, best)
            at_r, at_c = np.where(nearer, rows + dr_, at_r), np.where(nearer, cols + dc, at_c)
    return points[at_r, at_c].reshape(-1, 3), normals[at_r, at_c].reshape(-1, 3)


def check_target(target, size: tuple[int, int], channels: int | None = None) -> np.ndarray:
    """The target as (H, W, C) float64 of the frame's ``size`` (W, H) and, when given, its number of
    ``channels`` (a ValueError otherwise)."""
    target = np.asarray(target, np.float64)
    if target.ndim == 2:
        target = target[..., None]
    W, H = size
    if target.ndim != 3 or target.shape[:2] != (H, W):
        raise ValueError(f"grad: the target is {target.shape[1]}x{target.shape[0]}, the frame {W}x{H}")
    if channels is not None and target.shape[2] != channels:
        raise ValueError(f"grad: the target has {target.shape[2]} channel(s), the frame {channels}")
    return target


def check_loss(loss) -> None:
    """A ValueError unless ``loss`` is one of :data:`LOSSES` or a callable."""
    if not callable(loss) and loss not in LOSSES:
        raise ValueError(f"grad: loss must be one of {', '.join(LOSSES)} or a callable (got {loss!r})")


def variables_of(prepared: Prepared, values: dict[str, float], names: Sequence[str]) -> dict[str, Any]:
    """``values`` with the parameters ``names`` as opaque AD Float64 (a new value is a new kernel
    input, not a new kernel: a literal would recompile), their gradients not yet enabled."""
    import drjit as dr

    variables: dict[str, Any] = dict(values)
    for name in names:
        variables[name] = dr.opaque(prepared.xp.mod.Float64, float(values[name]))
    return variables


def warped(prepared: Prepared, variables: dict[str, Any]) -> list:
    """The frame's AD channels (W·H each) at ``variables``: the held ideal render through the warp
    and the vignetting (Lensfun pa where the scene has it or its coefficients are variables)."""
    stage = prepared.stage
    optical = stage.lens.optical is not None or any(not isinstance(variables[n], float) for n in warp_ad.VIGNETTING)
    flat = prepared.ideal_flat
    if prepared.breathing_pitch is not None:  # fx, fy = z'/pitch follow the focus distance
        from lenssim.camera.thinlens import sensor_distance_of

        image_distance = sensor_distance_of(prepared.focal_length_m, variables["camera.focus_distance_m"])
        variables = dict(
            variables,
            **{
                "camera.fx_px": image_distance / prepared.breathing_pitch[0],
                "camera.fy_px": image_distance / prepared.breathing_pitch[1],
            },
        )
    if prepared.held_depth is not None:  # the thin lens's defocus of the held pinhole render
        Hi, Wi, C = prepared.ideal.shape
        radius = prepared.focal_length_m / (2.0 * variables["camera.f_number"])
        flat = defocus_ad.defocus_ad(
            flat,
            (Wi, Hi),
            C,
            prepared.held_depth,
            radius,
            variables["camera.focus_distance_m"],
            prepared.fx_ideal,
            prepared.xp,
        )
    channels = warp_ad.warp_ad(
        prepared.ideal,
        stage.K_ideal,
        prepared.size,
        variables,
        prepared.xp,
        stage.lens.supersample,
        model=prepared.model,
        natural=prepared.natural,
        optical=optical,
        held_surface=prepared.held_surface,
        flat=flat,
    )
    if prepared.sensor is None:
        return channels
    return expectation.expected_dn(  # the sensor's expected raw DN
        prepared.sensor,
        channels,
        variables["sensor.gain_dn_per_e"],
        variables["sensor.black_level_dn"],
        variables["sensor.exposure_ms"] * 1e-3,
    )


def loss_and_gradient(
    prepared: Prepared,
    values: dict[str, float],
    names: Sequence[str],
    target: np.ndarray,
    loss: str | Callable[[list, list], Any] = "l2",
) -> tuple[float, dict[str, float], list]:
    """(loss, gradient by name, the image's AD channels) of the frame at ``values`` (every name of
    :data:`lenssim.lens.warp_ad.PARAMETERS`) against ``target``, the ideal render held."""
    import drjit as dr

    check_loss(loss)
    xp = prepared.xp
    variables = variables_of(prepared, values, names)
    for name in names:
        dr.enable_grad(variables[name])
    channels = warped(prepared, variables)
    goal = [xp.mod.Float(np.ascontiguousarray(target[..., c], np.float32).ravel()) for c in range(target.shape[2])]
    if loss == "ssim":  # 1 − mean SSIM: its gradient with respect to the frame in numpy, taken back
        from lenssim.frame import ssim

        frame = image_of(prepared, channels, np.float64)
        m = ssim.ssim_map(frame, target)
        towards = -ssim.ssim_gradient(m, frame)  # ∂(1 − S̄)/∂frame
        terms = [
            dr.sum(c * xp.mod.Float(np.ascontiguousarray(towards[..., k], np.float32).ravel()))
            for k, c in enumerate(channels)
        ]
        value = terms[0]
        for term in terms[1:]:
            value = value + term
        dr.backward(value)  # Σ ∂(1 − S̄)/∂frame · ∂frame/∂parameter
        reported = 1.0 - m.mean
    else:
        if callable(loss):
            value = loss(channels, goal)
        else:
            error = dr.square if loss == "l2" else dr.abs
            value = sum(dr.mean(error(c - g)) for c, g in zip(channels, goal, strict=True)) / len(goal)
        dr.backward(value)
        reported = float(np.asarray(dr.detach(value)).ravel()[0])
    gradient = {name: float(np.asarray(dr.grad(variables[name])).ravel()[0]) for name in names}
    return reported, gradient, channels


def image_of(prepared: Prepared, channels: list, dtype=np.float32) -> np.ndarray:
    """The frame (H, W, C) of AD channels (W·H each; their values, detached)."""
    import drjit as dr

    W, H = prepared.size
    return np.stack([np.asarray(dr.detach(c), dtype) for c in channels], -1).reshape(H, W, -1)


def grad(
    scene,
    params: Sequence[str],
    target: np.ndarray,
    loss: str | Callable[[list, list], Any] = "l2",
    renderer: Renderer | None = None,
) -> GradResult:
    """The loss of ``scene``'s frame against ``target`` ((H, W, C) float, the frame's size) and its
    gradient with respect to ``params`` (scene keys: ``camera.fx_px``, ``camera.fy_px``,
    ``camera.principal_point_px`` (or ``.0`` / ``.1``), ``lens.distortion.k1`` … ``s4`` (the
    fisheye's ``k1`` … ``k4``), ``lens.vignetting.optical.k1`` … ``k3``, ``camera.pose`` (or
    ``.0`` … ``.5``: a move δ = (ω rad, v m) in the camera frame away from the scene's pose,
    :mod:`lenssim.camera.pose_delta`), a thin lens's ``camera.focus_distance_m`` and
    ``camera.f_number``, and with a [sensor] ``sensor.gain_dn_per_e``, ``sensor.black_level_dn``
    and ``sensor.exposure_ms``: the frame is then the sensor's expected raw DN, and ``target`` a
    raw frame (H, W, 1) for a Bayer or monochrome sensor).

    ``loss``: "l2" (mean squared difference over pixels and channels), "l1" (mean absolute), "ssim"
    (1 − the mean SSIM of Wang et al. 2004: :mod:`lenssim.frame.ssim`), or a callable (image
    channels, target channels: lists of Dr.Jit AD arrays of W·H) → a Dr.Jit scalar."""
    names = names_for(scene, params)
    check_loss(loss)
    target = check_target(target, (scene.camera.width, scene.camera.height))  # before the render
    prepared = prepare(scene, renderer, pose=moves_pose(names), focus=moves_focus(names))
    target = check_target(target, prepared.size, prepared.channels)
    value, gradient, channels = loss_and_gradient(prepared, prepared.values, names, target, loss)
    return GradResult(value, gradient, image_of(prepared, channels))


def scene_keys(scene, values: dict[str, float]) -> dict:
    """The scene keys (``--set``'s dotted names) and values that give ``scene`` the parameters
    ``values`` (names of :func:`parameter_names`): the principal point as one [cx, cy] (its other
    component the scene's), and a pose move as the scene's own kind of pose, ``camera.position``,
    ``look_at`` and ``up`` (the moved camera's centre, a point on its axis 1 m ahead, its −y axis)
    or ``camera.rotation`` and ``translation``."""
    from lenssim.camera.pose_delta import moved_pose

    camera = scene.camera
    out: dict = {}
    for name, value in values.items():
        if name.startswith("camera.principal_point_px."):
            pair = out.setdefault("camera.principal_point_px", [float(camera.K[0, 2]), float(camera.K[1, 2])])
            pair[int(name[-1])] = float(value)
        elif name not in warp_ad.POSE:
            out[name] = float(value)
    delta = [float(values.get(name, 0.0)) for name in warp_ad.POSE]
    if any(name in values for name in warp_ad.POSE):
        R, t = moved_pose(camera.rotation, camera.translation, delta)
        if scene.raw.get("camera", {}).get("rotation") is not None:
            out.update({"camera.rotation": R.tolist(), "camera.translation": t.tolist()})
        else:
            centre = -R.T @ t
            out.update(
                {
                    "camera.position": centre.tolist(),
                    "camera.look_at": (centre + R[2]).tolist(),
                    "camera.up": (-R[1]).tolist(),
                }
            )
    return out


def scene_at(scene, values: dict[str, float]):
    """``scene`` with the parameters ``values`` (:func:`scene_keys`)."""
    import json

    return scene.with_overrides([f"{key}={json.dumps(value)}" for key, value in scene_keys(scene, values).items()])
