"""The warp as a differentiable function of the camera's intrinsics, its OpenCV (or OpenCV
fisheye) distortion, its vignetting (natural cos⁴, Lensfun pa) and a small move of its pose.

:func:`warp_ad` evaluates the same mapping as :func:`lenssim.lens.warp.apply_lens` at one sample per
output pixel and its ss×ss footprint (its source position in the ideal image through the inverse lens model,
:func:`lenssim.lens.distortion.rays_from_distorted_normalized` with the same iteration counts, then
a bilinear tap of the ideal image) on Dr.Jit's AD arrays, with fx, fy, cx, cy and the OpenCV
coefficients as variables, so that ``drjit.backward`` gives the gradient of any loss of the
warped image with respect to them. The ideal image is held fixed: it is a sampling of the
scene's radiance on the overscanned ideal camera, which the output camera's parameters do not
change; their effect is where the output pixels look in it. The gradient is exact for that
piecewise-bilinear image (it jumps where a source position crosses an ideal pixel's centre line).

The vignetting is the lens stage's factor (:func:`lenssim.lens.vignetting.vignetting_factor`'s
natural and optical terms, the same functions) on each output pixel's chief ray: cos⁴ of the ray
the intrinsics and coefficients give, and Lensfun's pa polynomial about the principal point
(cx, cy), its coefficients k1, k2, k3 variables too.

The pose (``camera.pose``, a 6-vector δ on SE(3): :mod:`lenssim.camera.pose_delta`) moves the
camera away from the held render's: each output pixel's ray, from the moved camera, meets the
surface its ray met at δ = 0 (its tangent plane there, from a chief-ray pass: exact for planes),
and that point's image in the held render is sampled (a background at infinity moves by the
rotation alone). This is the held render's view from the moved camera, as long as what it shows
was in the held render (no disocclusion, within the overscan): a move of at most a few pixels,
which :func:`lenssim.frame.fit.fit` keeps by rendering again at each level's start. Its source
position is the warp's own at δ = 0 plus the reprojection's change from its value at δ = 0, so
the frame at δ = 0 is the warp's, bit for bit.

Units: pixels (K), the OpenCV model's own (coefficients), Lensfun's (pa, r = 1 at the image
corner), rad and m (the pose). No lateral colour or mechanical vignetting (what
:func:`lenssim.frame.grad.grad` refuses).
"""

from __future__ import annotations

import types

import numpy as np

from lenssim.camera.pose_delta import reference_point
from lenssim.lens.distortion import MODELS, rays_from_distorted_normalized
from lenssim.lens.vignetting import cos4_from_ray, optical_factor_at
from lenssim.lens.warp import _sample_footprint
from lenssim.lens.xp import dr_math


def _module_names(mod) -> dict:
    return {name: getattr(mod, name) for name in ("Float", "Float64", "UInt32", "Int32")}


#: The parameters :func:`warp_ad` differentiates, by their scene keys.
INTRINSICS = ("camera.fx_px", "camera.fy_px", "camera.principal_point_px.0", "camera.principal_point_px.1")
#: The models the warp differentiates through, and their coefficients' scene keys.
MODEL_COEFFICIENTS = {
    model: tuple(f"lens.distortion.{name}" for name in MODELS[model]) for model in ("opencv", "fisheye")
}
COEFFICIENTS = MODEL_COEFFICIENTS["opencv"]
#: Lensfun pa's coefficients (``[lens.vignetting] optical``), by their scene keys.
VIGNETTING = tuple(f"lens.vignetting.optical.{name}" for name in ("k1", "k2", "k3"))
#: The pose's move δ = (ω rad, v m), camera frame (:mod:`lenssim.camera.pose_delta`).
POSE = tuple(f"camera.pose.{i}" for i in range(6))
PARAMETERS = INTRINSICS + COEFFICIENTS + VIGNETTING + POSE


def parameters(model: str) -> tuple[str, ...]:
    """The differentiable parameters of a camera with distortion ``model`` ("opencv", "fisheye")."""
    return INTRINSICS + MODEL_COEFFICIENTS[model] + VIGNETTING + POSE


def ad_math(backend: str = "llvm"):
    """:func:`lenssim.lens.xp.dr_math` with Dr.Jit's AD arrays (``drjit.llvm.ad`` / ``drjit.cuda.ad``)."""
    import drjit as dr

    xp = dr_math(backend)
    xp.mod = dr.cuda.ad if backend == "cuda" else dr.llvm.ad
    return xp


def double_math(xp):
    """``xp`` (:func:`ad_math`) with its ``Float`` the float64 array: the same kernels in float64."""
    mod = xp.mod
    return types.SimpleNamespace(
        **{**vars(xp), "mod": types.SimpleNamespace(**{**_module_names(mod), "Float": mod.Float64})}
    )


def warp_ad(
    ideal: np.ndarray,
    K_ideal,
    size,
    values: dict,
    xp,
    supersample: int = 1,
    double: bool = False,
    model: str = "opencv",
    natural: bool = False,
    optical: bool = False,
    held_surface=None,
    flat=None,
) -> list:
    """The warped image's channels (C arrays of W·H, row-major, AD Float) of ``ideal`` (H_i, W_i, C)
    float32 on the ideal camera ``K_ideal``, for an output camera of ``size`` (W, H) whose
    parameters ``values`` (every name of :func:`parameters` of ``model`` → a float or an AD Float64)
    give K (no skew) and the distortion coefficients (``model``: "opencv", or "fisheye", the OpenCV
    fisheye's equidistant θ polynomial); ``supersample``: the warp's ss×ss footprint
    (:func:`lenssim.lens.warp._sample_footprint`, as the lens stage samples); ``double``: positions
    and taps in float64 instead of the frame's float32 (for difference quotients with small steps:
    float32 rounds a source position by ~1e-5 px); ``natural``: multiply by cos⁴ of the chief ray;
    ``optical``: by Lensfun pa with the coefficients :data:`VIGNETTING` of ``values``;
    ``held_surface``: (points, normals), each (W·H, 3) float64 in the held render's camera frame
    (NaN rows: no surface), the surface each output pixel's ray meets at δ = 0; with it, the
    pose's move :data:`POSE` of ``values`` is applied (see the module's text); ``flat``: the ideal
    image as an AD Float already (H_i·W_i·C values, row major, channel minor; e.g. the thin lens's
    defocus of it, :mod:`lenssim.lens.defocus_ad`), instead of ``ideal``'s values."""
    dr, mod = xp.dr, xp.mod
    if double:  # the same kernels, their float arrays in float64
        xp = double_math(xp)
        mod = xp.mod
    W, H = size
    Hi, Wi, C = ideal.shape
    if flat is None:
        flat = mod.Float(np.ascontiguousarray(ideal, np.float32).ravel())
    fx, fy, cx, cy = (values[name] for name in INTRINSICS)
    coeffs = tuple(values[name] for name in MODEL_COEFFICIENTS[model])
    ray_model = model == "fisheye"
    dist = types.SimpleNamespace(
        model=model, coeffs=coeffs, is_identity=False, is_wide=False, is_ray_model=ray_model, is_radial_pixel=False
    )
    idx = dr.arange(mod.UInt32, W * H)
    u, v = mod.Float64(idx % W), mod.Float64(idx // W)
    xd, yd = (u - cx) / fx, (v - cy) / fy
    x, y, z = rays_from_distorted_normalized(xd, yd, dist, None, size, xp)
    xn, yn = (x / z, y / z) if ray_model else (x, y)  # a unit ray: its ideal image point
    Ki = np.asarray(K_ideal, np.float64)
    if held_surface is not None:
        xn, yn = _moved_view(xn, yn, (x, y, z), values, held_surface, mod)
    qx = mod.Float(float(Ki[0, 0]) * xn + float(Ki[0, 1]) * yn + float(Ki[0, 2]))
    qy = mod.Float(float(Ki[1, 1]) * yn + float(Ki[1, 2]))
    channels = _sample_footprint(flat, Hi, Wi, C, W, H, qx, qy, int(supersample), xp, per_pixel=True)
    if not (natural or optical):
        return channels
    factor = 1.0  # the lens stage's product, in its order (vignetting_factor)
    if natural:
        factor = factor * cos4_from_ray(x, y, z)
    if optical:
        factor = factor * optical_factor_at(u, v, cx, cy, size, tuple(values[name] for name in VIGNETTING))
    factor = mod.Float(factor)
    return [value * factor for value in channels]


def _moved_view(xn, yn, ray, values, held_surface, mod):
    """The ideal image point (x/z, y/z of the held render's camera) that each output pixel sees
    after the pose's move: ``(xn, yn)`` (the warp's own, at δ = 0) plus the change the move makes
    in :func:`lenssim.camera.pose_delta.reference_point`'s projection, that change minus its value
    at δ = 0 (the same kernel with δ held at 0), so that δ = 0 gives (xn, yn) bit for bit; at any
    δ the sum is the reprojection (its value at δ = 0 is (xn, yn) but for rounding). The change is
    taken along the ray with its derivatives with respect to the intrinsics and the distortion
    held (detached): it is 0 at δ = 0 for every ray, so they are exact there (where
    :func:`lenssim.frame.grad.grad` evaluates), and a fit's Jacobian within its moves of a pixel
    or so leaves out only their cross terms with δ (its values stay exact). That keeps the
    backward pass off the lens inverse a second time (4× its cost at 1280×960 with 8
    coefficients)."""
    import drjit as dr

    points, normals = held_surface
    F = mod.Float64
    P = [F(np.ascontiguousarray(points[:, k])) for k in range(3)]
    N = [F(np.ascontiguousarray(normals[:, k])) for k in range(3)]
    has = dr.isfinite(P[0]) & dr.isfinite(N[0])
    P = [dr.select(has, p, 0.0) for p in P]
    N = [dr.select(has, n, 0.0) for n in N]
    delta = [values[name] for name in POSE]
    still = [dr.opaque(F, 0.0) for _ in POSE]  # the same arithmetic at δ = 0 (opaque: not folded)
    held_ray = [c if isinstance(c, float) else dr.detach(c) for c in ray]

    def projected(d):
        X = reference_point(held_ray, P, N, d, has)
        return X[0] / X[2], X[1] / X[2]

    mx, my = projected(delta)
    sx, sy = projected(still)
    return xn + (mx - sx), yn + (my - sy)
