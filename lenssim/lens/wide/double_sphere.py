"""The double sphere camera model (``double_sphere``).

Source: V. Usenko, N. Demmel, D. Cremers, "The Double Sphere Camera Model", 3DV 2018
(arXiv:1807.08957) (also Basalt's DoubleSphereCamera).

Coefficients (ξ, α), ξ in [−1, 1], α in [0, 1]. With d1 = ‖(x, y, z)‖, k = ξ·d1 + z and
d2 = ‖(x, y, k)‖ (the ray onto the unit sphere, shifted by ξ along z, onto the second sphere):

    mx = x / (α·d2 + (1 − α)·k),  my = y / (α·d2 + (1 − α)·k)

    valid ray:  k > −w1·d2,  w1 = α/(1 − α) if α <= 0.5 else (1 − α)/α.

This is the paper's second-sphere condition taken as it is: the double sphere is the eucm with
β = 1 (a ucm) of the shifted ray (x, y, k), whose angle grows monotonically with the ray's angle θ
(d/dθ ∝ 1 + ξ·cos θ >= 0 for |ξ| <= 1), so the shifted ray must satisfy the eucm's condition
(α <= 0.5: positive denominator; α > 0.5: before the fold). In θ (solve (cos θ + ξ)² =
w1²·(1 + 2ξ·cos θ + ξ²) for the smaller root) it is cos θ > c*,

    c* = −ξ·(1 − w1²) − w1·√(1 − ξ²·(1 − w1²)),   max field = 2·acos(c*).

The paper (as Basalt's header documents it) states the cone as z > −w2·d1 with
w2 = (w1 + ξ)/√(2·w1·ξ + ξ² + 1); that agrees (c* = −w2) for ξ = 0 or α = 0.5 (w1 = 1), but not in
general: for ξ = 0.5, α = 0 (the ucm with ξ = 0.5, which projects to 120°) it stops at 116.6°; for
ξ = −0.9, α = 0.9 it admits rays to 51.6° while the image folds back at 32.9°. lenssim uses the
exact condition above, which is also the one consistent with the paper's unprojection domain (its
boundary circle unprojects to cos θ = c*).

    unprojection (the paper's), r² = mx² + my²:
        mz = (1 − α²·r²) / (α·√(1 − (2α − 1)·r²) + 1 − α)
        ray = (mz·ξ + √(mz² + (1 − ξ²)·r²)) / (mz² + r²) · (mx, my, mz) − (0, 0, ξ)    (a unit vector)
    valid point: r² <= 1/(2α − 1) when α > 0.5, every point otherwise.

ξ = 0 is the eucm with β = 1; α = 0 the ucm with the same ξ (for ξ in [0, 1]).
"""

from __future__ import annotations

import math

from lenssim.lens.wide.eucm import eucm_bound, eucm_mz, eucm_w
from lenssim.lens.wide.model import WideModel, coeffs, cone_limit_deg, inside_disk, outside, ratio, sqrt0


def ds_cos_theta_max(xi: float, alpha: float) -> float:
    """c*: the cosine of the largest ray angle the double sphere projects (module docstring)."""
    w1 = eucm_w(alpha)
    q = 1.0 - w1 * w1
    return -xi * q - w1 * math.sqrt(max(0.0, 1.0 - xi * xi * q))


def ds_project(x, y, z, c, xp):
    """double_sphere: camera rays (x, y, z) -> (mx, my, valid); c = (ξ, α)."""
    xi, alpha = coeffs(c, 2)
    r2 = x * x + y * y
    k = xi * xp.sqrt(r2 + z * z) + z
    d2 = xp.sqrt(r2 + k * k)
    inv = ratio(1.0, alpha * d2 + (1.0 - alpha) * k, 0.0, xp)
    return x * inv, y * inv, k > -eucm_w(alpha) * d2


def ds_unproject(mx, my, c, xp):
    """double_sphere: normalized points -> unit rays (x, y, z, valid); c = (ξ, α)."""
    xi, alpha = coeffs(c, 2)
    r2 = mx * mx + my * my
    mz = eucm_mz(r2, alpha, 1.0, xp)
    s = ratio(mz * xi + sqrt0(mz * mz + (1.0 - xi * xi) * r2, xp), mz * mz + r2, 0.0, xp)
    return s * mx, s * my, s * mz - xi, inside_disk(r2, eucm_bound(alpha, 1.0))


def ds_max_field_deg(c) -> float:
    """double_sphere: 2·acos(c*), degrees."""
    return cone_limit_deg(ds_cos_theta_max(*coeffs(c, 2)))


def ds_domain_problems(c) -> list[tuple[str, str]]:
    """double_sphere: ξ in [−1, 1], α in [0, 1]."""
    xi, alpha = coeffs(c, 2)
    out = []
    if outside(xi, -1.0, 1.0):
        out.append(("xi", "must be in [-1, 1] (double sphere)"))
    if outside(alpha, 0.0, 1.0):
        out.append(("alpha", "must be in [0, 1] (double sphere)"))
    return out


DOUBLE_SPHERE = WideModel(
    name="double_sphere",
    params=("xi", "alpha"),
    citation="V. Usenko, N. Demmel, D. Cremers, The Double Sphere Camera Model, 3DV 2018 (arXiv:1807.08957)",
    project=ds_project,
    unproject=ds_unproject,
    max_field_deg=ds_max_field_deg,
    domain_problems=ds_domain_problems,
)
