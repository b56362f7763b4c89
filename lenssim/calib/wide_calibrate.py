"""lenssim's own calibration of the wide-angle models: least squares over K, the model and the poses.

``calibrate(model, object_points, image_points, size)`` fits fx, fy, cx, cy (no skew), the model's
coefficients (in the order of ``[lens.distortion]`` and dataset.json's ``dist_coeffs``) and every
view's pose (rvec, tvec: X_cam = R(rvec)·X + t, OpenCV) to the observed pixels with
``scipy.optimize.least_squares`` (Levenberg–Marquardt; the trust-region reflective method with the
model's domain as bounds when that leaves it), with an outlier rejection (:data:`REJECT_FACTOR`).

Models (:data:`MODELS`): ``double_sphere`` (ξ, α), ``eucm`` (α, β), ``ucm`` (ξ), ``omni`` (ξ, k1, k2,
p1, p2: the unified model + radtan, cv2.omnidir's), ``fov`` (w), ``fisheye`` (Kannala–Brandt k1..k4,
cv2.fisheye's), and the fixed mappings ``equidistant``, ``equisolid``, ``stereographic``,
``orthographic_fisheye`` (K only). Each projection is written here once more with its analytic
derivatives with respect to the ray (x, y, z) and to the coefficients (:func:`project_jac`); its
values are those of :mod:`lenssim.lens.wide` (and :func:`lenssim.lens.distortion.fisheye_project`),
and tests/calib/test_wide_calibration.py holds the derivatives to finite differences. The pose part of
the Jacobian is the chain rule through ``cv2.Rodrigues``'s own derivative of R with respect to rvec.

The starting point uses nothing of the truth (:func:`initial_guess`): the principal point at the
image centre, the model's neutral coefficients (:attr:`Model.neutral`: e.g. the double sphere's
ξ = 0, α = 0.5, the stereographic mapping), and fx = fy from a search over the field: for each
assumed angle off the axis of the farthest observed point (30°..120°), the focal length that puts it
there, every view's pose from a PnP on the points unprojected with that guess (in a virtual camera
looking at the view's points, so that rays past 90° off the axis take part), scored by the median
reprojection error; the best few candidates are refined on a subset of the points (the double
sphere's best also restarted along its f–ξ valley), the lowest RMS refined on all of them.
Standard errors (``Fit.std``) come from the Jacobian at the solution and the residuals' spread.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from lenssim.lens.wide import WIDE_MODELS
from lenssim.lens.xp import NP

#: Columns of the intrinsics in the parameter vector, before the coefficients.
INTRINSICS = ("fx", "fy", "cx", "cy")


@dataclasses.dataclass(frozen=True)
class Model:
    """One model's projection with derivatives.

    name, params: as ``[lens.distortion]`` names them, in storage order.
    neutral: the coefficients the fit starts from (no truth used).
    lower, upper: the box the coefficients are kept in (the model's domain, slightly inside).
    jac: (x, y, z, c) -> (m (N, 2), dm/dX (N, 2, 3), dm/dc (N, 2, p)).
    """

    name: str
    params: tuple[str, ...]
    neutral: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    jac: Callable


# -- the models' projections and their derivatives -------------------------------------------------
def _divided(x, y, n, gn_X, gn_c):
    """m = (x, y)/n and its derivatives, from n's gradients gn_X (N, 3) and gn_c (N, p)."""
    inv = 1.0 / np.where(np.abs(n) > 1e-300, n, 1e-300)
    m = np.stack([x * inv, y * inv], -1)
    N = len(x)
    dX = np.zeros((N, 2, 3))
    dX[:, 0, 0] = inv
    dX[:, 1, 1] = inv
    dX -= (m * inv[:, None])[:, :, None] * gn_X[:, None, :]
    dc = -(m * inv[:, None])[:, :, None] * gn_c[:, None, :]
    return m, dX, dc


def _eucm_jac(x, y, z, c):
    alpha, beta = c
    r2 = x * x + y * y
    d = np.sqrt(beta * r2 + z * z)
    n = alpha * d + (1.0 - alpha) * z
    di = 1.0 / np.where(d > 1e-300, d, 1e-300)
    gn_X = np.stack([alpha * beta * x * di, alpha * beta * y * di, alpha * z * di + (1.0 - alpha)], -1)
    gn_c = np.stack([d - z, alpha * r2 * 0.5 * di], -1)
    return _divided(x, y, n, gn_X, gn_c)


def _ucm_parts(x, y, z, xi):
    d = np.sqrt(x * x + y * y + z * z)
    di = 1.0 / np.where(d > 1e-300, d, 1e-300)
    n = z + xi * d
    gn_X = np.stack([xi * x * di, xi * y * di, 1.0 + xi * z * di], -1)
    return n, gn_X, d[:, None]


def _ucm_jac(x, y, z, c):
    n, gn_X, gn_c = _ucm_parts(x, y, z, c[0])
    return _divided(x, y, n, gn_X, gn_c)


def _ds_jac(x, y, z, c):
    xi, alpha = c
    d1 = np.sqrt(x * x + y * y + z * z)
    d1i = 1.0 / np.where(d1 > 1e-300, d1, 1e-300)
    k = xi * d1 + z
    gk = np.stack([xi * x * d1i, xi * y * d1i, xi * z * d1i + 1.0], -1)
    d2 = np.sqrt(x * x + y * y + k * k)
    d2i = 1.0 / np.where(d2 > 1e-300, d2, 1e-300)
    gd2 = (np.stack([x, y, np.zeros_like(x)], -1) + k[:, None] * gk) * d2i[:, None]
    n = alpha * d2 + (1.0 - alpha) * k
    gn_X = alpha * gd2 + (1.0 - alpha) * gk
    gn_xi = alpha * k * d1 * d2i + (1.0 - alpha) * d1
    gn_c = np.stack([gn_xi, d2 - k], -1)
    return _divided(x, y, n, gn_X, gn_c)


def _omni_jac(x, y, z, c):
    xi, k1, k2, p1, p2 = c
    n, gn_X, gn_xi = _ucm_parts(x, y, z, xi)
    mu, dX_u, dxi_u = _divided(x, y, n, gn_X, gn_xi)
    xu, yu = mu[:, 0], mu[:, 1]
    r2 = xu * xu + yu * yu
    g = 1.0 + r2 * (k1 + r2 * k2)
    dg = k1 + 2.0 * k2 * r2
    xy = xu * yu
    xd = xu * g + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xu * xu)
    yd = yu * g + p1 * (r2 + 2.0 * yu * yu) + 2.0 * p2 * xy
    J = np.empty((len(x), 2, 2))  # d(xd, yd)/d(xu, yu)
    J[:, 0, 0] = g + 2.0 * xu * xu * dg + 2.0 * p1 * yu + 6.0 * p2 * xu
    J[:, 0, 1] = 2.0 * xy * dg + 2.0 * p1 * xu + 2.0 * p2 * yu
    J[:, 1, 0] = J[:, 0, 1]
    J[:, 1, 1] = g + 2.0 * yu * yu * dg + 6.0 * p1 * yu + 2.0 * p2 * xu
    dX = np.einsum("nij,njk->nik", J, dX_u)
    dc = np.empty((len(x), 2, 5))
    dc[:, :, 0] = np.einsum("nij,nj->ni", J, dxi_u[:, :, 0])
    dc[:, 0, 1:] = np.stack([xu * r2, xu * r2 * r2, 2.0 * xy, r2 + 2.0 * xu * xu], -1)
    dc[:, 1, 1:] = np.stack([yu * r2, yu * r2 * r2, r2 + 2.0 * yu * yu, 2.0 * xy], -1)
    return np.stack([xd, yd], -1), dX, dc


def _radial_jac(x, y, z, c, F):
    """A model r = F(θ) along the ray's azimuth, θ = atan2(ρ, z), ρ = ‖(x, y)‖: m = (x, y)·s,
    s = F(θ)/ρ. ``F(theta, c)`` -> (F, dF/dθ, dF/dc (N, p), F'(0) (scalar), dF'(0)/dc (p,)) where
    F'(0) is the slope on the axis (there s = F'(0)/z)."""
    rho = np.sqrt(x * x + y * y)
    on_axis = rho <= 0.0
    rs = np.where(on_axis, 1.0, rho)
    q = rho * rho + z * z
    qi = 1.0 / np.where(q > 1e-300, q, 1e-300)
    theta = np.arctan2(rho, z)
    f, fp, fc, slope0, slope0_c = F(theta, c)
    zs = np.where(np.abs(z) > 1e-300, z, 1e-300)
    s = np.where(on_axis, slope0 / zs, f / rs)
    s_rho_over_rho = np.where(on_axis, 0.0, (fp * z * rho * qi - f) / (rs * rs * rs))
    s_z = np.where(on_axis, -slope0 / (zs * zs), -fp * qi)
    s_c = np.where(on_axis[:, None], np.asarray(slope0_c)[None, :] / zs[:, None], fc / rs[:, None])
    m = np.stack([x * s, y * s], -1)
    N = len(x)
    dX = np.empty((N, 2, 3))
    dX[:, 0, 0] = s + x * x * s_rho_over_rho
    dX[:, 0, 1] = x * y * s_rho_over_rho
    dX[:, 0, 2] = x * s_z
    dX[:, 1, 0] = dX[:, 0, 1]
    dX[:, 1, 1] = s + y * y * s_rho_over_rho
    dX[:, 1, 2] = y * s_z
    dc = np.stack([x[:, None] * s_c, y[:, None] * s_c], 1)
    return m, dX, dc


def _kb(theta, c):
    t2 = theta * theta
    k1, k2, k3, k4 = c
    f = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    fp = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    fc = np.stack([theta * t2, theta * t2**2, theta * t2**3, theta * t2**4], -1)
    return f, fp, fc, 1.0, (0.0, 0.0, 0.0, 0.0)


def _fov(theta, c):
    (w,) = c
    a = 2.0 * math.tan(0.5 * w)
    da = 1.0 + 0.25 * a * a  # d a / d w
    sn, cs = np.sin(theta), np.cos(theta)
    den = cs * cs + a * a * sn * sn
    g = np.arctan2(a * sn, cs)
    f = g / w
    fp = a / (w * den)
    fc = ((sn * cs / den) * da / w - g / (w * w))[:, None]
    return f, fp, fc, a / w, (da / w - a / (w * w),)


def _fixed(r, dr):
    def F(theta, c):
        return r(theta), dr(theta), np.zeros((len(theta), 0)), 1.0, ()

    return F


def _fov_jac(x, y, z, c):
    return _radial_jac(x, y, z, c, _fov)


def _kb_jac(x, y, z, c):
    return _radial_jac(x, y, z, c, _kb)


def _fixed_jac(F):
    def jac(x, y, z, c):
        return _radial_jac(x, y, z, c, F)

    return jac


INF = math.inf
#: name -> Model, every family lenssim calibrates itself.
MODELS: dict[str, Model] = {
    m.name: m
    for m in (
        Model("double_sphere", ("xi", "alpha"), (0.0, 0.5), (-1.0, 0.0), (1.0, 1.0), _ds_jac),
        Model("eucm", ("alpha", "beta"), (0.5, 1.0), (0.0, 1e-6), (1.0, 1e3), _eucm_jac),
        Model("ucm", ("xi",), (1.0,), (0.0,), (1e3,), _ucm_jac),
        Model("omni", ("xi", "k1", "k2", "p1", "p2"), (1.0, 0.0, 0.0, 0.0, 0.0), (0.0, -INF, -INF, -INF, -INF),
              (1e3, INF, INF, INF, INF), _omni_jac),
        Model("fov", ("w",), (1.0,), (1e-6,), (math.pi - 1e-6,), _fov_jac),
        Model("fisheye", ("k1", "k2", "k3", "k4"), (0.0,) * 4, (-INF,) * 4, (INF,) * 4, _kb_jac),
        Model("equidistant", (), (), (), (), _fixed_jac(_fixed(lambda t: t, np.ones_like))),
        Model("equisolid", (), (), (), (),
              _fixed_jac(_fixed(lambda t: 2.0 * np.sin(0.5 * t), lambda t: np.cos(0.5 * t)))),
        Model("stereographic", (), (), (), (),
              _fixed_jac(_fixed(lambda t: 2.0 * np.tan(0.5 * t), lambda t: 1.0 / np.cos(0.5 * t) ** 2))),
        Model("orthographic_fisheye", (), (), (), (), _fixed_jac(_fixed(np.sin, np.cos))),
    )
}  # fmt: skip


def model(name: str) -> Model:
    """The :class:`Model` of ``name`` (ValueError naming the known ones otherwise)."""
    if name not in MODELS:
        raise ValueError(f"no lenssim calibration for distortion model {name!r} (known: {', '.join(MODELS)})")
    return MODELS[name]


def project_jac(name: str, X, c):
    """(m (N, 2), dm/dX (N, 2, 3), dm/dc (N, 2, p)): the normalized point of camera-frame points X
    (N, 3) (any direction) under model ``name`` with coefficients ``c``, and its derivatives."""
    X = np.asarray(X, np.float64).reshape(-1, 3)
    with np.errstate(all="ignore"):
        return model(name).jac(X[:, 0], X[:, 1], X[:, 2], tuple(float(v) for v in c))


def pixels(name: str, X, intrinsics, c) -> np.ndarray:
    """Pixels (N, 2) of camera-frame points: u = fx·mx + cx, v = fy·my + cy."""
    fx, fy, cx, cy = intrinsics
    m = project_jac(name, X, c)[0]
    return np.stack([fx * m[:, 0] + cx, fy * m[:, 1] + cy], -1)


def valid_rays(name: str, X, c) -> np.ndarray:
    """Where the model (lenssim's own projection) has a pixel for the camera-frame points X."""
    X = np.asarray(X, np.float64).reshape(-1, 3)
    if name == "fisheye":
        return np.isfinite(X).all(axis=1) & (np.linalg.norm(X, axis=1) > 0)
    with np.errstate(all="ignore"):
        return np.asarray(WIDE_MODELS[name].project(X[:, 0], X[:, 1], X[:, 2], tuple(c), NP)[2], bool)


def unproject(name: str, uv, intrinsics, c) -> np.ndarray:
    """Unit rays (N, 3) of pixels under the model (NaN where the pixel has none)."""
    fx, fy, cx, cy = intrinsics
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    mx, my = (uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy
    if name == "fisheye":
        return _kb_unproject(mx, my, tuple(float(v) for v in c))
    with np.errstate(all="ignore"):
        x, y, z, valid = WIDE_MODELS[name].unproject(mx, my, tuple(float(v) for v in c), NP)
    rays = np.stack([x, y, z], -1)
    return np.where(np.asarray(valid, bool)[:, None], rays, np.nan)


def _kb_unproject(mx, my, k) -> np.ndarray:
    """Kannala–Brandt: unit rays of normalized points, θ from θd by Newton; NaN where it does not
    converge on the increasing branch (lenssim.lens.distortion's inverse raises there instead)."""
    td = np.hypot(mx, my)
    t = td.copy()
    with np.errstate(all="ignore"):
        for _ in range(50):
            t2 = t * t
            f = t * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))) - td
            fp = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
            t = t - f / fp
        t2 = t * t
        res = t * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))) - td
        fp = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
        ok = (np.abs(res) < 1e-10 * (1.0 + td)) & (t >= 0) & (t < math.pi) & (fp > 0)
        s = np.where(td > 1e-300, np.sin(t) / np.where(td > 1e-300, td, 1.0), 1.0)
    rays = np.stack([mx * s, my * s, np.cos(t)], -1)
    return np.where(ok[:, None], rays, np.nan)


# -- poses --------------------------------------------------------------------------------------------
def _cv2():
    import cv2

    return cv2


def _rotation_to_z(d) -> np.ndarray:
    """A rotation R with R·d = e_z (the smallest one)."""
    cv2 = _cv2()
    d = np.asarray(d, np.float64) / np.linalg.norm(d)
    axis = np.cross(d, [0.0, 0.0, 1.0])
    s, c = np.linalg.norm(axis), float(d[2])
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return cv2.Rodrigues(axis / s * math.atan2(s, c))[0]


def pose_from_rays(obj, rays, min_cos: float = 0.2):
    """(rvec, tvec) of a view from its object points (N, 3) and their unit rays (N, 3) in the camera
    frame (NaN rays are left out), or None: a PnP (IPPE for a flat target, SQPnP otherwise) in a
    virtual camera turned towards the rays' mean, on the rays within acos(min_cos) of it."""
    cv2 = _cv2()
    obj = np.asarray(obj, np.float64)
    rays = np.asarray(rays, np.float64)
    ok = np.isfinite(rays).all(axis=1)
    if ok.sum() < 4:
        return None
    mean = rays[ok].mean(axis=0)
    if np.linalg.norm(mean) < 1e-9:
        return None
    Rv = _rotation_to_z(mean)
    r = rays @ Rv.T
    ok &= r[:, 2] > min_cos * np.linalg.norm(r, axis=1)
    if ok.sum() < 4:
        return None
    p = r[ok, :2] / r[ok, 2:3]
    X = obj[ok]
    flat = np.ptp(X[:, 2]) < 1e-9 * max(1.0, float(np.ptp(X[:, :2])))
    flags = cv2.SOLVEPNP_IPPE if flat else cv2.SOLVEPNP_SQPNP
    try:
        ok_pnp, rvec, tvec = cv2.solvePnP(X, p, np.eye(3), None, flags=flags)
    except cv2.error:
        return None
    if not ok_pnp:
        return None
    Rp = cv2.Rodrigues(rvec)[0]
    R = Rv.T @ Rp
    t = Rv.T @ tvec.ravel()
    return cv2.Rodrigues(R)[0].ravel(), t


# -- the fit --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Fit:
    """A calibration's result. intrinsics: (fx, fy, cx, cy); coeffs: the model's, in its order;
    rvecs, tvecs: per view; rms_px: √(mean over points of the squared pixel distance), as
    cv2.calibrateCamera's, over the points kept (``inliers``); per_view_rms_px; initial: the starting
    point's intrinsics and coefficients (and the field angle the search chose); nfev: residual
    evaluations; message: the optimizer's; std: the standard errors of the intrinsics and coefficients."""

    model: str
    intrinsics: tuple[float, float, float, float]
    coeffs: tuple[float, ...]
    rvecs: list
    tvecs: list
    rms_px: float
    per_view_rms_px: list
    initial: dict
    nfev: int = 0
    success: bool = True
    message: str = ""
    #: per view, which points the fit kept (``reject``)
    inliers: list = dataclasses.field(default_factory=list)
    #: standard errors of fx, fy, cx, cy and the coefficients (:func:`_std`)
    std: list = dataclasses.field(default_factory=list)

    @property
    def rejected(self) -> int:
        """How many points the outlier rejection left out."""
        return int(sum((~np.asarray(k, bool)).sum() for k in self.inliers))

    @property
    def K(self) -> np.ndarray:
        fx, fy, cx, cy = self.intrinsics
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _views(object_points, image_points):
    objs = [np.asarray(o, np.float64).reshape(-1, 3) for o in object_points]
    imgs = [np.asarray(i, np.float64).reshape(-1, 2) for i in image_points]
    if not objs or len(objs) != len(imgs) or any(len(o) != len(i) for o, i in zip(objs, imgs, strict=True)):
        raise ValueError("object_points and image_points: one (N, 3) and one (N, 2) array per view, N alike")
    return objs, imgs


def residuals_and_jacobian(name, params, objs, imgs, want_jac=True):
    """The residuals (pixels predicted − observed, stacked per view, point, (u, v)) of the parameter
    vector [fx, fy, cx, cy, coeffs..., (rvec, tvec) per view] and its Jacobian (dense)."""
    cv2 = _cv2()
    mdl = model(name)
    p = len(mdl.params)
    fx, fy, cx, cy = params[:4]
    c = tuple(params[4 : 4 + p])
    n_cols = 4 + p + 6 * len(objs)
    res, rows = [], []
    for i, (obj, img) in enumerate(zip(objs, imgs, strict=True)):
        base = 4 + p + 6 * i
        rvec, t = params[base : base + 3], params[base + 3 : base + 6]
        R, dR = cv2.Rodrigues(np.asarray(rvec, np.float64))
        X = obj @ R.T + t
        m, dmX, dmc = project_jac(name, X, c)
        uv = np.stack([fx * m[:, 0] + cx, fy * m[:, 1] + cy], -1)
        res.append((uv - img).ravel())
        if not want_jac:
            continue
        N = len(obj)
        J = np.zeros((N, 2, n_cols))
        J[:, 0, 0] = m[:, 0]
        J[:, 1, 1] = m[:, 1]
        J[:, 0, 2] = 1.0
        J[:, 1, 3] = 1.0
        scale = np.array([fx, fy])[None, :, None]
        J[:, :, 4 : 4 + p] = scale * dmc
        duX = scale * dmX  # (N, 2, 3)
        # dX/drvec_k = dR/drvec_k · X_obj (cv2.Rodrigues: dR[k] is d vec(R, row-major) / d rvec_k)
        dXdr = np.einsum("kij,nj->nik", dR.reshape(3, 3, 3), obj)  # (N, 3 coords, 3 k)
        J[:, :, base : base + 3] = np.einsum("nac,nck->nak", duX, dXdr)
        J[:, :, base + 3 : base + 6] = duX
        rows.append(J.reshape(2 * N, n_cols))
    r = np.concatenate(res)
    return (r, np.concatenate(rows)) if want_jac else (r, None)


def _view_rms(name, intr, c, obj, img, rvec, t):
    cv2 = _cv2()
    R = cv2.Rodrigues(np.asarray(rvec, np.float64))[0]
    uv = pixels(name, obj @ R.T + t, intr, c)
    d2 = ((uv - img) ** 2).sum(axis=1)
    return float(np.sqrt(np.mean(d2))) if np.isfinite(d2).all() else math.inf


#: The angles off the axis (degrees) the initial search tries for the farthest observed point.
FIELD_SEARCH_DEG = (30.0, 45.0, 60.0, 75.0, 90.0, 100.0, 110.0, 120.0)


def initial_guess(name: str, object_points, image_points, size) -> list[dict]:
    """Starting points, best first: [{"intrinsics", "coeffs", "rvecs", "tvecs", "score_px",
    "assumed_half_field_deg"}] (no truth used: see the module docstring). score_px is the median
    reprojection error of the start; views whose PnP failed start at the median pose."""
    objs, imgs = _views(object_points, image_points)
    mdl = model(name)
    W, H = size
    cx, cy = 0.5 * (W - 1), 0.5 * (H - 1)
    c0 = mdl.neutral
    all_uv = np.concatenate(imgs)
    r_obs = float(np.hypot(all_uv[:, 0] - cx, all_uv[:, 1] - cy).max())
    out: list[dict] = []
    for deg in FIELD_SEARCH_DEG:
        th = math.radians(deg)
        ray = np.array([[math.sin(th), 0.0, math.cos(th)]])
        if not valid_rays(name, ray, c0)[0]:
            continue
        mr = float(project_jac(name, ray, c0)[0][0, 0])
        if not (np.isfinite(mr) and mr > 0):
            continue
        f = r_obs / mr
        intr = (f, f, cx, cy)
        rvecs: list[np.ndarray | None] = []
        tvecs: list[np.ndarray | None] = []
        errs = []
        for obj, img in zip(objs, imgs, strict=True):
            pose = pose_from_rays(obj, unproject(name, img, intr, c0))
            if pose is None:
                rvecs.append(None)
                tvecs.append(None)
                continue
            rvecs.append(pose[0])
            tvecs.append(pose[1])
            R = _cv2().Rodrigues(pose[0])[0]
            uv = pixels(name, obj @ R.T + pose[1], intr, c0)
            errs.append(np.linalg.norm(uv - img, axis=1))
        if not errs:
            continue
        ok_r = [r for r in rvecs if r is not None]
        ok_t = [t for t in tvecs if t is not None]
        rvecs_all = [r if r is not None else np.median(ok_r, axis=0) for r in rvecs]
        tvecs_all = [t if t is not None else np.median(ok_t, axis=0) for t in tvecs]
        e = np.concatenate(errs)
        score = float(np.median(e[np.isfinite(e)])) if np.isfinite(e).any() else math.inf
        out.append(
            {
                "intrinsics": intr,
                "coeffs": tuple(c0),
                "rvecs": rvecs_all,
                "tvecs": tvecs_all,
                "score_px": score,
                "assumed_half_field_deg": deg,
                "views_without_pose": len(objs) - len(errs),
            }
        )
    out.sort(key=lambda start: float(start["score_px"]))
    return out


def _vector(start) -> np.ndarray:
    """The parameter vector of a start {"intrinsics", "coeffs", "rvecs", "tvecs"}."""
    return np.concatenate(
        [np.asarray(start["intrinsics"], np.float64), np.asarray(start["coeffs"], np.float64)]
        + [np.concatenate([np.ravel(r), np.ravel(t)]) for r, t in zip(start["rvecs"], start["tvecs"], strict=True)]
    )


def _refine(name, x0, objs, imgs, max_nfev):
    """least_squares from x0: Levenberg–Marquardt (MINPACK), and when it ends with a coefficient
    outside the model's domain (or a focal length <= 0), the trust-region reflective method with the
    domain as bounds from there. Returns (x, nfev, success, message)."""
    from scipy.optimize import least_squares

    mdl = model(name)
    p = len(mdl.params)
    lo = np.full(len(x0), -np.inf)
    hi = np.full(len(x0), np.inf)
    lo[:2] = 1e-6
    lo[4 : 4 + p], hi[4 : 4 + p] = mdl.lower, mdl.upper

    def fun(x):
        r = residuals_and_jacobian(name, x, objs, imgs, want_jac=False)[0]
        return np.where(np.isfinite(r), r, 1e6)

    def jac(x):
        J = residuals_and_jacobian(name, x, objs, imgs)[1]
        return np.where(np.isfinite(J), J, 0.0)

    tol = {"xtol": 1e-12, "ftol": 1e-12, "gtol": 1e-12, "x_scale": "jac"}
    sol = least_squares(fun, x0, jac=jac, method="lm", max_nfev=2 * max_nfev, **tol)
    nfev = int(sol.nfev)
    if np.all((sol.x >= lo) & (sol.x <= hi)) and np.isfinite(sol.cost):
        return sol.x, nfev, bool(sol.success), str(sol.message)
    margin = 1e-9 * (1.0 + np.abs(np.where(np.isfinite(lo), lo, 0.0)) + np.abs(np.where(np.isfinite(hi), hi, 0.0)))
    start = sol.x if np.isfinite(sol.cost) else x0
    x1 = np.clip(start, lo + margin, hi - margin)  # strictly inside the box (trf needs it)
    sol = least_squares(fun, x1, jac=jac, bounds=(lo, hi), method="trf", max_nfev=max_nfev, **tol)
    return sol.x, nfev + int(sol.nfev), bool(sol.success), f"bounded: {sol.message}"


def _rms_of(name, x, objs, imgs) -> float:
    r = residuals_and_jacobian(name, x, objs, imgs, want_jac=False)[0].reshape(-1, 2)
    d2 = (r**2).sum(axis=1)
    return float(np.sqrt(np.mean(d2))) if np.isfinite(d2).all() else math.inf


#: The starts are compared on a subset of about this many points (every k-th point of each view).
SEARCH_POINTS = 400
#: Models whose focal length and ξ trade along a valley with a second minimum in it (the double
#: sphere: f/(1 + ξ), the paraxial focal length, is fixed by the data, ξ much less): from the best
#: start the fit is also restarted at these ξ, f moved to keep f/(1 + ξ) (calibrate).
VALLEY_XI = {"double_sphere": (-0.6, -0.3, 0.0, 0.3, 0.6)}

#: Outlier rejection: a point whose residual is more than this many times the median residual is left
#: out and the fit refined again, until the kept points stay the same (at most REJECT_ROUNDS times).
REJECT_FACTOR = 5.0
#: ... but never below this many pixels.
REJECT_MIN_PX = 0.1
REJECT_ROUNDS = 3


def _solution(name, x, p, n_views):
    intr = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
    c = tuple(float(v) for v in x[4 : 4 + p])
    rvecs = [x[4 + p + 6 * i : 4 + p + 6 * i + 3].copy() for i in range(n_views)]
    tvecs = [x[4 + p + 6 * i + 3 : 4 + p + 6 * i + 6].copy() for i in range(n_views)]
    return intr, c, rvecs, tvecs


def _std(name, x, objs, imgs, n_keep) -> list[float]:
    """Standard errors of the intrinsics and coefficients: √diag(s²·(JᵀJ)⁻¹) at the solution, s² the
    residuals' sum of squares per degree of freedom (the spread the fit's own residuals imply)."""
    r, J = residuals_and_jacobian(name, x, objs, imgs)
    dof = max(1, len(r) - len(x))
    try:
        cov = np.linalg.pinv(J.T @ J) * (float(r @ r) / dof)
    except np.linalg.LinAlgError:
        return [math.nan] * n_keep
    return [float(v) for v in np.sqrt(np.maximum(np.diag(cov)[:n_keep], 0.0))]


def calibrate(
    name: str,
    object_points,
    image_points,
    size,
    *,
    starts: int = 4,
    max_nfev: int = 200,
    reject: float | None = REJECT_FACTOR,
) -> Fit:
    """Fit ``name``'s K, coefficients and the poses to the observations (see the module docstring).

    object_points, image_points: per view (N_i, 3) target points and their (N_i, 2) observed pixels.
    size: (W, H). starts: how many of :func:`initial_guess`'s starting points (best first) are refined,
    each on a subset of the points (:data:`SEARCH_POINTS`), the double sphere's best also restarted
    along its valley (:data:`VALLEY_XI`); the lowest RMS is then refined on all the points. One start
    is not enough: the double sphere has a second minimum (ξ, α and f traded along the valley; on
    exact points of 12 views within 80° of the axis 0.015 px RMS above the truth's) that three of the
    four best starts can end in.
    reject: the points with a residual above ``reject`` times the median (and above
    :data:`REJECT_MIN_PX`) are left out and the fit refined again (None: keep all); ``Fit.inliers``
    says which were kept."""
    objs, imgs = _views(object_points, image_points)
    mdl = model(name)
    p = len(mdl.params)
    cands = initial_guess(name, objs, imgs, size)
    if not cands:
        raise ValueError(f"{name}: no starting point: the PnP failed in every view for every assumed field")
    total = sum(len(o) for o in objs)
    k = max(1, min(total // SEARCH_POINTS, min(len(o) for o in objs) // 8))
    sub_o, sub_i = [o[::k] for o in objs], [i[::k] for i in imgs]
    nfev = 0
    tried = []
    for start in cands[:starts]:
        x, n, ok, msg = _refine(name, _vector(start), sub_o, sub_i, max_nfev)
        nfev += n
        tried.append((_rms_of(name, x, sub_o, sub_i), x, start, ok, msg))
    rms, x, start, ok, msg = min(tried, key=lambda t: t[0])
    if name in VALLEY_XI:
        xi_at = 4 + mdl.params.index("xi")
        for xi0 in VALLEY_XI[name]:
            if abs(xi0 - x[xi_at]) < 0.1:
                continue
            y = x.copy()
            y[:2] *= (1.0 + xi0) / (1.0 + x[xi_at])
            y[xi_at] = xi0
            y, n, y_ok, y_msg = _refine(name, y, sub_o, sub_i, max_nfev)
            nfev += n
            r = _rms_of(name, y, sub_o, sub_i)
            if r < rms:
                rms, x, ok, msg = r, y, y_ok, y_msg
    if k > 1:
        x, n, ok, msg = _refine(name, x, objs, imgs, max_nfev)
        nfev += n
    inliers = [np.ones(len(o), bool) for o in objs]
    for _ in range(REJECT_ROUNDS if reject is not None else 0):
        d = np.hypot(*residuals_and_jacobian(name, x, objs, imgs, want_jac=False)[0].reshape(-1, 2).T)
        split = np.cumsum([len(o) for o in objs])[:-1]
        kept = np.concatenate(inliers)
        limit = max(float(reject or 0.0) * float(np.median(d[kept])), REJECT_MIN_PX)
        new = [v <= limit for v in np.split(d, split)]
        if all(np.array_equal(a, b) for a, b in zip(new, inliers, strict=True)) or any(v.sum() < 4 for v in new):
            break
        inliers = new
        x, n, ok, msg = _refine(
            name, x, [o[v] for o, v in zip(objs, inliers, strict=True)],
            [i[v] for i, v in zip(imgs, inliers, strict=True)], max_nfev,
        )  # fmt: skip
        nfev += n
    objs_in = [o[v] for o, v in zip(objs, inliers, strict=True)]
    imgs_in = [i[v] for i, v in zip(imgs, inliers, strict=True)]
    intr, c, rvecs, tvecs = _solution(name, x, p, len(objs))
    per_view = [
        _view_rms(name, intr, c, o, im, rv, tv) for o, im, rv, tv in zip(objs_in, imgs_in, rvecs, tvecs, strict=True)
    ]
    rms = _rms_of(name, x, objs_in, imgs_in)
    return Fit(
        model=name,
        intrinsics=intr,
        coeffs=c,
        rvecs=rvecs,
        tvecs=tvecs,
        rms_px=rms,
        per_view_rms_px=per_view,
        initial={
            "intrinsics": [float(v) for v in start["intrinsics"]],
            "coeffs": [float(v) for v in start["coeffs"]],
            "assumed_half_field_deg": start["assumed_half_field_deg"],
            "score_px": start["score_px"],
        },
        nfev=nfev,
        success=ok,
        message=msg,
        inliers=inliers,
        std=_std(name, x, objs_in, imgs_in, 4 + p),
    )
