"""The lens's best OpenCV fit: how far OpenCV's distortion models can follow a real lens.

Data: chief rays (:mod:`lenssim.lenssystem.chief`) of object points on the in-focus plane
(camera-frame depth ``focus_distance``; directions when focused at infinity), chosen so that
their image points fall on a ``grid`` (24 × 18) over the whole image, corners and edges
included (pixel centres −0.5 … W−0.5). The lens is rotationally symmetric about the principal
point, so one fan of 64 chief rays along the +x field (G wavelength) gives the image height as
a function of the field, tan θ ↦ r; inverting it places one object point per grid pixel
(X/Z, Y/Z) = t(r)·(Δu·pitch_x, Δv·pitch_y)/r; the chief rays of those points, traced exactly
per channel, are the data. Points whose chief ray is blocked are left out (``points`` counts
the rest); ``max_normalised_radius`` is the largest √(x′² + y′²) among them (the models are
fitted inside it only).

Model: OpenCV's projection (``cv2.projectPoints``, *camera calibration and 3D reconstruction*),
with K fixed to the camera's (paraxial, G) K: the ideal point (x′, y′) = (X/Z, Y/Z), r² = x′²+y′²,

    x″ = x′·(1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶) + 2p1 x′y′ + p2(r² + 2x′²) + s1 r² + s2 r⁴
    y″ = y′·(…)/(…) + p1(r² + 2y′²) + 2p2 x′y′ + s3 r² + s4 r⁴

then the sensor tilt (τx, τy) of OpenCV's ``computeTiltProjectionMatrix``, then u = fx·x‴ + cx,
v = fy·y‴ + cy. Three models: ``opencv5`` (k1, k2, p1, p2, k3), ``opencv8`` (+ k4, k5, k6:
``CALIB_RATIONAL_MODEL``), ``opencv14`` (+ s1 … s4, τx, τy: ``CALIB_THIN_PRISM_MODEL |
CALIB_TILTED_MODEL``), each fitted by least squares on the pixel residuals (with a negligible
ridge that keeps ill-determined coefficients finite, :func:`fit_models`), started from the
previous model's solution (so RMS₁₄ ≤ RMS₈ ≤ RMS₅, to within that ridge). With K fixed, the
rational model follows a channel whose magnification differs from G's only with large
coefficients (numerator and denominator growing together); the ridge bounds them.
``rms_px`` is √(mean |residual|²) over the points (cv2.calibrateCamera's definition),
``max_px`` the largest |residual|. tests/lenssystem/test_chief_fit.py checks the formulas
against ``cv2.projectPoints``.
"""

from __future__ import annotations

import math

import numpy as np

from lenssim.lenssystem.chief import chief_rays, pixel_to_sensor, sensor_to_pixel

#: OpenCV's distortion coefficients, in its order; the three models and their lengths.
NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y")
MODELS = {"opencv5": 5, "opencv8": 8, "opencv14": 14}
GRID = (24, 18)
FAN = 64
#: Levenberg–Marquardt iterations at most per model; the ridge weight (see :func:`fit_models`).
MAX_ITERATIONS = 200
RIDGE = 1e-9

DEFINITION = (
    "OpenCV's distortion (cv2.projectPoints) with K fixed to the camera's, least-squares fitted per channel "
    "to the chief rays of object points on the in-focus plane whose images fill a grid over the whole image "
    "(corners included), with a 1e-9 ridge on each coefficient's pixel pattern; rms_px = sqrt(mean "
    "|residual|²), max_px = max |residual| over those points. "
    "opencv5: k1 k2 p1 p2 k3; opencv8: + k4 k5 k6 (rational); opencv14: + s1 s2 s3 s4 tau_x tau_y "
    "(thin prism, tilted sensor)"
)


def distort(xn, yn, coeffs):
    """OpenCV's distorted normalised coordinates (x‴, y‴) of ideal ones (module docstring);
    ``coeffs`` in :data:`NAMES` order, 0 … 14 of them (missing ones are 0)."""
    c = np.zeros(14)
    c[: len(coeffs)] = coeffs
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tx, ty = c
    x, y = np.asarray(xn, np.float64), np.asarray(yn, np.float64)
    r2 = x * x + y * y
    r4, r6 = r2 * r2, r2 * r2 * r2
    radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
    if tx == 0 and ty == 0:
        return xd, yd
    T = tilt_matrix(tx, ty)
    w = T[2, 0] * xd + T[2, 1] * yd + T[2, 2]
    return (T[0, 0] * xd + T[0, 1] * yd + T[0, 2]) / w, (T[1, 0] * xd + T[1, 1] * yd + T[1, 2]) / w


def tilt_matrix(tau_x: float, tau_y: float) -> np.ndarray:
    """OpenCV's ``computeTiltProjectionMatrix`` (radians)."""
    cx, sx, cy, sy = math.cos(tau_x), math.sin(tau_x), math.cos(tau_y), math.sin(tau_y)
    rot_x = np.array([[1, 0, 0], [0, cx, sx], [0, -sx, cx]])
    rot_y = np.array([[cy, 0, -sy], [0, 1, 0], [sy, 0, cy]])
    rot = rot_y @ rot_x
    proj = np.array([[rot[2, 2], 0, -rot[0, 2]], [0, rot[2, 2], -rot[1, 2]], [0, 0, 1]])
    return proj @ rot


def project_normalised(xn, yn, K, coeffs) -> np.ndarray:
    """Pixels (N, 2) of ideal normalised points through OpenCV's model."""
    xd, yd = distort(xn, yn, coeffs)
    return np.column_stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def jacobian(xn, yn, K, coeffs) -> np.ndarray:
    """d(u, v)/d(coefficients): (2N, len(coeffs)), rows u₀, v₀, u₁, v₁, … as
    :func:`project_normalised`'s output ravelled; analytic but for τx, τy (central differences)."""
    n = len(coeffs)
    c = np.zeros(14)
    c[:n] = coeffs
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tx, ty = c
    x, y = np.asarray(xn, np.float64), np.asarray(yn, np.float64)
    r2 = x * x + y * y
    r4, r6 = r2 * r2, r2 * r2 * r2
    num = 1 + k1 * r2 + k2 * r4 + k3 * r6
    den = 1 + k4 * r2 + k5 * r4 + k6 * r6
    zero = np.zeros_like(x)
    # d(x″, y″)/dc, columns in NAMES order (τ: filled below)
    dx_cols = [
        x * r2 / den,
        x * r4 / den,
        2 * x * y,
        r2 + 2 * x * x,
        x * r6 / den,
        -x * num * r2 / den**2,
        -x * num * r4 / den**2,
        -x * num * r6 / den**2,
        r2,
        r4,
        zero,
        zero,
    ]
    dy_cols = [
        y * r2 / den,
        y * r4 / den,
        r2 + 2 * y * y,
        2 * x * y,
        y * r6 / den,
        -y * num * r2 / den**2,
        -y * num * r4 / den**2,
        -y * num * r6 / den**2,
        zero,
        zero,
        r2,
        r4,
    ]
    dx, dy = np.column_stack(dx_cols[: min(n, 12)]), np.column_stack(dy_cols[: min(n, 12)])
    if tx != 0 or ty != 0:  # through the tilt: (x‴, y‴) = (T₀·d, T₁·d) / (T₂·d), d = (x″, y″, 1)
        radial = num / den
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
        T = tilt_matrix(tx, ty)
        w = T[2, 0] * xd + T[2, 1] * yd + T[2, 2]
        xt = (T[0, 0] * xd + T[0, 1] * yd + T[0, 2]) / w
        yt = (T[1, 0] * xd + T[1, 1] * yd + T[1, 2]) / w
        a, b = ((T[0, 0] - xt * T[2, 0]) / w)[:, None], ((T[0, 1] - xt * T[2, 1]) / w)[:, None]
        cc, d = ((T[1, 0] - yt * T[2, 0]) / w)[:, None], ((T[1, 1] - yt * T[2, 1]) / w)[:, None]
        dx, dy = a * dx + b * dy, cc * dx + d * dy
    J = np.empty((2 * len(x), n))
    J[0::2, : dx.shape[1]] = K[0, 0] * dx + K[0, 1] * dy
    J[1::2, : dy.shape[1]] = K[1, 1] * dy
    for i in range(12, n):  # τx, τy
        h = 1e-7
        up, down = c.copy(), c.copy()
        up[i] += h
        down[i] -= h
        J[:, i] = ((project_normalised(x, y, K, up) - project_normalised(x, y, K, down)) / (2 * h)).ravel()
    return J


def _ridge_scales(xn, yn, K, n) -> np.ndarray:
    """s_j (px per unit coefficient): the RMS over the points of coefficient j's pixel pattern."""
    J0 = jacobian(xn, yn, K, np.zeros(n))
    s = np.sqrt((J0 * J0).sum(axis=0) / max(len(xn), 1))
    return np.where(s > 0, s, 1.0)


def _levenberg_marquardt(fun, jac, x0, iterations: int = MAX_ITERATIONS) -> np.ndarray:
    """Minimise |fun(x)|² from ``x0``: Marquardt-scaled damping (×10 / ÷10), stopping when a
    step with damping ≤ 10⁻⁶ lowers the cost by less than 10⁻¹⁵ of it or no damped step lowers it. numpy and
    LAPACK only, so the same input gives the same bits in any process (scipy's MINPACK did not:
    its result moved with its work arrays' memory alignment)."""
    x = np.array(x0, np.float64)
    r = fun(x)
    cost = float(r @ r)
    damping = 1e-3
    for _ in range(iterations):
        J = jac(x)
        A, g = J.T @ J, J.T @ r
        d = np.diag(A).copy()
        d[d <= 0] = 1.0
        while damping < 1e16:
            try:
                step = np.linalg.solve(A + damping * np.diag(d), -g)
            except np.linalg.LinAlgError:  # singular to working precision (a degenerate lens's
                damping *= 10.0  # points): more damping makes it diagonal-dominant
                continue
            trial = x + step
            r_trial = fun(trial)
            c_trial = float(r_trial @ r_trial)
            if np.isfinite(c_trial) and c_trial < cost:
                break
            damping *= 10.0
        else:
            break
        # converged: a (nearly) Gauss-Newton step that no longer lowers the cost
        done = cost - c_trial <= 1e-15 * cost and damping <= 1e-6
        x, r, cost = trial, r_trial, c_trial
        damping = max(damping * 0.1, 1e-15)
        if done:
            break
    return x


def fit_models(xn, yn, uv, K) -> dict:
    """{model: {"dist_coeffs", "dist_coeffs_order", "rms_px", "max_px"}} for the three models,
    fitted to pixels ``uv`` (N, 2) of ideal normalised points (xn, yn) with K fixed.

    Each minimises Σ|residual|² + (RIDGE·s⊙c)²·N (:data:`RIDGE`, s from :func:`_ridge_scales`):
    a coefficient whose pixel pattern has RMS a px costs as much as RIDGE·a px of residual RMS,
    nothing for what a lens shows, but it keeps the coefficients finite where the data do not
    pin them down (a small field, or a channel's magnification, which the rational model only
    reaches as k → ∞). opencv5 is linear in its coefficients with K fixed and is solved in closed
    form; opencv8 and opencv14 by :func:`_levenberg_marquardt` from the previous model's solution."""
    xn, yn, uv = np.asarray(xn, np.float64), np.asarray(yn, np.float64), np.asarray(uv, np.float64)
    weight = RIDGE * np.sqrt(len(xn))

    def data(c):
        return (project_normalised(xn, yn, K, c) - uv).ravel()

    out, start = {}, np.zeros(0)
    for name, n in MODELS.items():
        ridge = weight * _ridge_scales(xn, yn, K, n)
        if n == 5:  # one exact Gauss-Newton step from 0
            J0 = np.vstack([jacobian(xn, yn, K, np.zeros(5)), np.diag(ridge)])
            coeffs = np.linalg.lstsq(J0, -np.concatenate([data(np.zeros(5)), np.zeros(5)]), rcond=None)[0]
        else:
            x0 = np.concatenate([start, np.zeros(n - len(start))])
            coeffs = _levenberg_marquardt(
                lambda c, ridge=ridge: np.concatenate([data(c), ridge * c]),
                lambda c, ridge=ridge: np.vstack([jacobian(xn, yn, K, c), np.diag(ridge)]),
                x0,
            )
        e = np.hypot(*data(coeffs).reshape(-1, 2).T)
        out[name] = {
            "dist_coeffs": [float(c) for c in coeffs],
            "dist_coeffs_order": list(NAMES[:n]),
            "rms_px": float(np.sqrt(np.mean(e**2))),
            "max_px": float(e.max()),
        }
        start = coeffs
    return out


def _camera_rays(lens, tx, ty, depth_mm):
    """Lens-frame object points (or directions at infinity) of camera directions (tx, ty, 1)."""
    if math.isinf(depth_mm):
        return None, np.column_stack([-tx, -ty, np.ones_like(tx)])
    return np.column_stack([tx * depth_mm, ty * depth_mm, lens.entrance_pupil_z_mm - np.full_like(tx, depth_mm)]), None


def _chief_pixels(lens, wavelength_nm, tx, ty, depth_mm, principal_point, pitch_m):
    points, directions = _camera_rays(lens, tx, ty, depth_mm)
    hits = chief_rays(lens, wavelength_nm, points, directions).sensor_mm
    return sensor_to_pixel(hits, principal_point, pitch_m)


def image_height_fan(lens, wavelength_nm, depth_mm, r_needed_mm, f_mm):
    """(t, r): a fan of chief rays along the +x field, t = X/Z, r the image height on the sensor
    (mm), over the monotone, unblocked part reaching ``r_needed_mm`` where the lens allows."""
    t_hi = 1.1 * r_needed_mm / f_mm
    for _ in range(8):
        t = np.linspace(0.0, t_hi, FAN)
        points, directions = _camera_rays(lens, t, np.zeros_like(t), depth_mm)
        r = -chief_rays(lens, wavelength_nm, points, directions).sensor_mm[:, 0]
        ok = np.isfinite(r)
        ok[1:] &= np.diff(r) > 0
        good = int(np.argmin(ok)) if not ok.all() else FAN
        if good < FAN or r[-1] >= r_needed_mm:
            return t[:good], r[:good]
        t_hi *= 1.2 * r_needed_mm / r[-1]
    return t, r


def field_points(lens, K, image_size, pitch_m, depth_mm, grid=GRID):
    """(tx, ty) camera directions X/Z, Y/Z (M,) whose G chief rays land on the pixel grid (the
    grid pixels the lens reaches), and those grid pixels (M, 2)."""
    from scipy.interpolate import CubicSpline

    W, H = image_size
    pp = (float(K[0, 2]), float(K[1, 2]))
    u, v = np.linspace(-0.5, W - 0.5, grid[0]), np.linspace(-0.5, H - 0.5, grid[1])
    uu, vv = np.meshgrid(u, v)
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    s = -pixel_to_sensor(uv, pp, pitch_m)  # (Δu·pitch, Δv·pitch) in mm: the object side's direction
    r = np.hypot(s[:, 0], s[:, 1])
    f_mm = float(K[0, 0]) * pitch_m[0] * 1e3
    t_fan, r_fan = image_height_fan(lens, lens.primary_nm, depth_mm, float(r.max()), f_mm)
    if len(t_fan) < 4:
        return np.zeros(0), np.zeros(0), np.zeros((0, 2))
    inside = r <= r_fan[-1]
    t = np.zeros_like(r)
    t[inside] = CubicSpline(r_fan, t_fan)(r[inside])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(r > 0, t / np.where(r > 0, r, 1.0), 0.0)
    return (s[inside, 0] * scale[inside], s[inside, 1] * scale[inside], uv[inside])


def opencv_fit(lens, K, image_size, pitch_m, channel_names=("R", "G", "B"), grid=GRID) -> dict:
    """The truth's ``opencv_fit`` entry: per channel the three models' coefficients, RMS and
    maximum residual (px), from chief rays over the whole field (module docstring)."""
    K = np.asarray(K, np.float64)
    depth_mm = lens.focus_distance_mm
    pp = (float(K[0, 2]), float(K[1, 2]))
    tx, ty, _ = field_points(lens, K, image_size, pitch_m, depth_mm, grid)
    channels = {}
    n_points = {}
    for name, w in zip(channel_names, lens.wavelengths_nm, strict=True):
        uv = _chief_pixels(lens, w, tx, ty, depth_mm, pp, pitch_m)
        ok = np.isfinite(uv).all(axis=1)
        n_points[name] = int(ok.sum())
        channels[name] = fit_models(tx[ok], ty[ok], uv[ok], K) if ok.sum() >= 16 else None
    radius = float(np.hypot(tx, ty).max()) if len(tx) else 0.0
    return {
        "definition": DEFINITION,
        "K": K.tolist(),
        "object_depth_m": None if math.isinf(depth_mm) else depth_mm * 1e-3,
        "grid": list(grid),
        "points": n_points,
        "max_normalised_radius": radius,
        "channels": channels,
    }
