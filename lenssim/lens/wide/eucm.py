"""The enhanced unified camera model (``eucm``).

Source: B. Khomutenko, G. Garcia, P. Martinet, "An Enhanced Unified Camera Model", IEEE Robotics
and Automation Letters 1(1), 2016; the validity sets and the closed-form unprojection as in
V. Usenko, N. Demmel, D. Cremers, "The Double Sphere Camera Model", 3DV 2018
(also Basalt's ExtendedUnifiedCamera, COLMAP's EUCM).

Coefficients (α, β), α in [0, 1], β > 0. With d = √(β·(x² + y²) + z²):

    mx = x / (α·d + (1 − α)·z),  my = y / (α·d + (1 − α)·z)

    valid ray:  z > −w·d,  w = α/(1 − α) if α <= 0.5 else (1 − α)/α
        (α <= 0.5: the positive denominator; α > 0.5: the fold, as for the ucm: the eucm is
        1/(√β·(1 − α)) times the ucm with ξ = α/(1 − α) of the ray (√β·x, √β·y, z)).
    max field:  2·θmax, θmax = π/2 + atan2(w·√β, √(1 − w²))
        (the ray at θ, cos θ < 0, meets z = −w·d where tan²θ = (1 − w²)/(w²·β)).

    unprojection, r² = mx² + my²:
        mz = (1 − β·α²·r²) / (α·√(1 − (2α − 1)·β·r²) + 1 − α),   ray = (mx, my, mz)/‖(mx, my, mz)‖
    valid point: r² <= 1/(β·(2α − 1)) when α > 0.5, every point otherwise.

α = 0 is the pinhole; α = 0.5, β = 1 the stereographic fisheye (2x the ucm with ξ = 1); α = 1,
β = 1 the orthographic fisheye.
"""

from __future__ import annotations

import math

from lenssim.lens.wide.model import WideModel, coeffs, inside_disk, outside, ratio, sqrt0


def eucm_w(alpha: float) -> float:
    """w of the valid cone z > −w·d (Usenko et al. 2018)."""
    return alpha / (1.0 - alpha) if alpha <= 0.5 else (1.0 - alpha) / alpha


def eucm_mz(r2, alpha: float, beta: float, xp):
    """mz of the unprojection: the root of α·√(β·r² + mz²) + (1 − α)·mz = 1 (rationalised)."""
    den = alpha * sqrt0(1.0 - (2.0 * alpha - 1.0) * beta * r2, xp) + 1.0 - alpha
    return ratio(1.0 - beta * alpha * alpha * r2, den, 0.0, xp)


def eucm_bound(alpha: float, beta: float) -> float:
    """The largest r² inside the image: 1/(β·(2α − 1)) for α > 0.5, inf otherwise."""
    return 1.0 / (beta * (2.0 * alpha - 1.0)) if alpha > 0.5 else math.inf


def eucm_project(x, y, z, c, xp):
    """eucm: camera rays (x, y, z) -> (mx, my, valid); c = (α, β)."""
    alpha, beta = coeffs(c, 2)
    d = xp.sqrt(beta * (x * x + y * y) + z * z)
    inv = ratio(1.0, alpha * d + (1.0 - alpha) * z, 0.0, xp)
    return x * inv, y * inv, z > -eucm_w(alpha) * d


def eucm_unproject(mx, my, c, xp):
    """eucm: normalized points -> unit rays (x, y, z, valid); c = (α, β)."""
    alpha, beta = coeffs(c, 2)
    r2 = mx * mx + my * my
    mz = eucm_mz(r2, alpha, beta, xp)
    inv = ratio(1.0, xp.sqrt(r2 + mz * mz), 0.0, xp)
    return mx * inv, my * inv, mz * inv, inside_disk(r2, eucm_bound(alpha, beta))


def eucm_max_field_deg(c) -> float:
    """eucm: 2·(π/2 + atan2(w·√β, √(1 − w²))), degrees (360 at α = 0.5)."""
    alpha, beta = coeffs(c, 2)
    w = eucm_w(alpha)
    return 2.0 * math.degrees(
        0.5 * math.pi + math.atan2(w * math.sqrt(max(beta, 0.0)), math.sqrt(max(0.0, 1.0 - w * w)))
    )


def eucm_domain_problems(c) -> list[tuple[str, str]]:
    """eucm: α in [0, 1], β > 0."""
    alpha, beta = coeffs(c, 2)
    out = []
    if outside(alpha, 0.0, 1.0):
        out.append(("alpha", "must be in [0, 1] (EUCM)"))
    if outside(beta, 0.0, math.inf, lo_open=True):
        out.append(("beta", "must be > 0 (EUCM)"))
    return out


EUCM = WideModel(
    name="eucm",
    params=("alpha", "beta"),
    citation="B. Khomutenko, G. Garcia, P. Martinet, An Enhanced Unified Camera Model, IEEE RA-L 1(1), 2016",
    project=eucm_project,
    unproject=eucm_unproject,
    max_field_deg=eucm_max_field_deg,
    domain_problems=eucm_domain_problems,
)
