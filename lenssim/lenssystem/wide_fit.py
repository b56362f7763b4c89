"""How well each wide-angle model follows a real lens: the best fit of ``ds``, ``eucm``, ``ucm``,
``kb`` (cv2.fisheye), ``omni`` and ``fov`` to the lens's chief rays over its field.

Data: the same as the OpenCV fit (:func:`lenssim.lenssystem.fit.field_points`): camera directions
(X/Z, Y/Z) whose chief rays land on a grid over the whole image, and the pixels they land on,
per channel. Model: u = s·fx·mx + skew·my + cx, v = s·fy·my + cy with (mx, my) the model's
projection of the ray (X/Z, Y/Z, 1) (:mod:`lenssim.lens.wide`, or cv2.fisheye's for ``kb``), K
the camera's paraxial K with one free focal scale s (the wide models' focal lengths are not the
paraxial ones: a double sphere's is f/(1 + ξ) on the axis). Fitted by scipy's bounded least
squares on the pixel residuals, each parameter inside its model's domain; ``rms_px`` is
√(mean |residual|²) and ``max_px`` the largest |residual| over the points.
"""

from __future__ import annotations

import numpy as np

from lenssim.lens.distortion import fisheye_project
from lenssim.lens.wide import WIDE_MODELS
from lenssim.lens.xp import NP

#: The fit names (as ``lenssim lens info --fit`` takes them) → lenssim's model, its start, bounds.
FITS: dict[str, tuple[str, tuple[float, ...], tuple[tuple[float, float], ...]]] = {
    "ds": ("double_sphere", (0.0, 0.5), ((-1.0, 1.0), (0.0, 1.0))),
    "eucm": ("eucm", (0.5, 1.0), ((0.0, 1.0), (1e-6, 100.0))),
    "ucm": ("ucm", (0.5,), ((0.0, 10.0),)),
    "omni": ("omni", (0.5, 0.0, 0.0, 0.0, 0.0), ((0.0, 10.0),) + ((-10.0, 10.0),) * 4),
    "fov": ("fov", (1.0,), ((1e-6, np.pi - 1e-6),)),
    "kb": ("fisheye", (0.0, 0.0, 0.0, 0.0), ((-10.0, 10.0),) * 4),
}


def project(xn, yn, K, model: str, scale: float, coeffs) -> np.ndarray:
    """Pixels (N, 2) of the rays (xn, yn, 1) through ``model`` (a :data:`FITS` model name) with
    the focal lengths of K times ``scale``; NaN where the model has no projection."""
    K = np.asarray(K, np.float64)
    z = np.ones_like(xn)
    if model == "fisheye":
        mx, my = fisheye_project(xn, yn, z, tuple(coeffs), NP)
        valid = np.ones_like(xn, dtype=bool)
    else:
        mx, my, valid = WIDE_MODELS[model].project(xn, yn, z, tuple(coeffs), NP)
    u = scale * K[0, 0] * mx + K[0, 1] * my + K[0, 2]
    v = scale * K[1, 1] * my + K[1, 2]
    return np.where(valid[:, None], np.stack([u, v], -1), np.nan)


def fit(xn, yn, uv, K, name: str) -> dict:
    """The best fit of :data:`FITS` ``name`` to pixels ``uv`` (N, 2) of the rays (xn, yn, 1):
    {"model", "focal_scale", "coefficients" (by name), "fx_px", "fy_px", "rms_px", "max_px"}."""
    from scipy.optimize import least_squares

    model, start, bounds = FITS[name]
    xn, yn, uv = np.asarray(xn, np.float64), np.asarray(yn, np.float64), np.asarray(uv, np.float64)

    def residual(p):
        r = project(xn, yn, K, model, p[0], p[1:]) - uv
        return np.where(np.isfinite(r), r, 1e3).ravel()  # a point the model cannot see costs 1000 px

    lower = [0.2] + [b[0] for b in bounds]
    upper = [5.0] + [b[1] for b in bounds]
    x0 = np.clip([1.0, *start], lower, upper)
    best = least_squares(residual, x0, bounds=(lower, upper), x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    e = np.hypot(*residual(best.x).reshape(-1, 2).T)
    params = ("k1", "k2", "k3", "k4") if model == "fisheye" else WIDE_MODELS[model].params
    K = np.asarray(K, np.float64)
    return {
        "model": model,
        "focal_scale": float(best.x[0]),
        "fx_px": float(best.x[0] * K[0, 0]),
        "fy_px": float(best.x[0] * K[1, 1]),
        "coefficients": {k: float(c) for k, c in zip(params, best.x[1:], strict=True)},
        "rms_px": float(np.sqrt(np.mean(e**2))),
        "max_px": float(e.max()),
    }


def lens_fits(lens, names, image_size, pitch_m: float) -> dict:
    """``lenssim lens info --fit``: each of ``names`` (:data:`FITS`, or "opencv" for OpenCV's three
    models with K fixed, :func:`lenssim.lenssystem.fit.fit_models`) fitted to the set-up lens's G
    chief rays on a sensor of ``image_size`` (W, H) px and square pixels of ``pitch_m`` (m),
    centred on the axis, K from the paraxial image scale (fx = fy = f/pitch)."""
    from lenssim.lenssystem import analysis
    from lenssim.lenssystem.fit import _chief_pixels, field_points, fit_models

    W, H = (int(image_size[0]), int(image_size[1]))
    f_px = analysis.paraxial_image_scale_mm(lens) * 1e-3 / pitch_m
    K = np.array([[f_px, 0.0, (W - 1) / 2.0], [0.0, f_px, (H - 1) / 2.0], [0.0, 0.0, 1.0]])
    pitch = (pitch_m, pitch_m)
    depth = lens.focus_distance_mm
    tx, ty, _ = field_points(lens, K, (W, H), pitch, depth)
    uv = _chief_pixels(lens, lens.primary_nm, tx, ty, depth, (K[0, 2], K[1, 2]), pitch)
    ok = np.isfinite(uv).all(axis=1)
    tx, ty, uv = tx[ok], ty[ok], uv[ok]
    fits = {}
    for name in names:
        if name == "opencv":
            fits[name] = fit_models(tx, ty, uv, K)
        else:
            fits[name] = fit(tx, ty, uv, K, name)
    field = 2.0 * np.degrees(np.arctan(np.hypot(tx, ty).max())) if len(tx) else 0.0
    return {
        "sensor": {"image_size": [W, H], "pixel_pitch_m": pitch_m},
        "K": K.tolist(),
        "points": int(len(tx)),
        "field_deg": float(field),
        "wavelength_nm": float(lens.primary_nm),
        "fits": fits,
    }


def format_fits(report: dict) -> str:
    """The text table of :func:`lens_fits`: one row per model, RMS and worst residual in px."""
    W, H = report["sensor"]["image_size"]
    pitch_um = report["sensor"]["pixel_pitch_m"] * 1e6
    lines = [
        f"fits to the chief rays ({report['points']} points over a {report['field_deg']:.4g}° field, "
        f"{report['wavelength_nm']:g} nm) on a {W}×{H} sensor of {pitch_um:g} µm pixels:",
        f"{'model':<10} {'rms_px':>10} {'max_px':>10}  parameters",
    ]
    for name, f in report["fits"].items():
        if name == "opencv":
            for sub, g in f.items():
                coeffs = ", ".join(
                    f"{k} {c:.4g}" for k, c in zip(g["dist_coeffs_order"], g["dist_coeffs"], strict=True)
                )
                lines.append(f"{sub:<10} {g['rms_px']:>10.4g} {g['max_px']:>10.4g}  {coeffs}")
            continue
        params = ", ".join(f"{k} {c:.6g}" for k, c in f["coefficients"].items())
        lines.append(f"{name:<10} {f['rms_px']:>10.4g} {f['max_px']:>10.4g}  fx {f['fx_px']:.6g} px, {params}")
    return "\n".join(lines)
