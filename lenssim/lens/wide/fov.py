"""The field-of-view model (``fov``).

Source: F. Devernay, O. Faugeras, "Straight lines have to be straight", Machine Vision and
Applications 13(1), 2001 (r_d = atan(2·r_u·tan(w/2))/w on the pinhole radius r_u = ‖(x, y)‖/z);
written on the ray with atan2, as in V. Usenko, N. Demmel, D. Cremers, "The Double Sphere Camera
Model", 3DV 2018, and Basalt's FovCamera, so that it holds past 90° off axis.

Coefficient (w,), 0 < w < π. With ρ = ‖(x, y)‖ and a = 2·tan(w/2):

    r_d = atan2(a·ρ, z) / w,   (mx, my) = r_d·(x, y)/ρ

    valid ray: every ray but the backward axis (θ < π: ρ > 0 or z > 0), as Basalt.
        r_d(θ) = atan2(a·sin θ, cos θ)/w has dr_d/dθ = a/(w·(cos²θ + a²·sin²θ)) > 0: it grows
        on all of [0, π), up to π/w.
    max field: 360°.

    unprojection, r_d = ‖(mx, my)‖, φ = w·r_d:
        ray ∝ (mx·sin φ/(a·r_d), my·sin φ/(a·r_d), cos φ), normalized
    valid point: r_d < π/w (the disk the rays fill; at π/w all would be the backward axis).

COLMAP's FOV (fx, fy, cx, cy, omega) is this model with omega = w for rays with z > 0 (it works
on x/z, y/z).
"""

from __future__ import annotations

import math

from lenssim.lens.wide.model import WideModel, coeffs, finite, off_backward_axis, outside, ratio


def fov_project(x, y, z, c, xp):
    """fov: camera rays (x, y, z) -> (mx, my, valid); c = (w,)."""
    (w,) = coeffs(c, 1)
    a = 2.0 * math.tan(0.5 * w)
    rho = xp.sqrt(x * x + y * y)
    s = ratio(xp.atan2(a * rho, z) / w, rho, a / w, xp)
    return x * s, y * s, off_backward_axis(rho, z)


def fov_unproject(mx, my, c, xp):
    """fov: normalized points -> unit rays (x, y, z, valid); c = (w,)."""
    (w,) = coeffs(c, 1)
    a = 2.0 * math.tan(0.5 * w)
    rd = xp.sqrt(mx * mx + my * my)
    phi = w * rd
    sin_a = xp.sin(phi) / a
    cos_phi = xp.cos(phi)
    inv = ratio(1.0, xp.sqrt(sin_a * sin_a + cos_phi * cos_phi), 0.0, xp)
    s = ratio(sin_a, rd, w / a, xp) * inv
    return mx * s, my * s, cos_phi * inv, (rd < math.pi / w) & finite(rd)


def fov_max_field_deg(c) -> float:
    """fov: 360 (the radius grows on all of [0, π))."""
    coeffs(c, 1)
    return 360.0


def fov_domain_problems(c) -> list[tuple[str, str]]:
    """fov: 0 < w < π."""
    (w,) = coeffs(c, 1)
    return [("w", "must be in (0, pi) (FOV)")] if outside(w, 0.0, math.pi, lo_open=True, hi_open=True) else []


FOV = WideModel(
    name="fov",
    params=("w",),
    citation="F. Devernay, O. Faugeras, Straight lines have to be straight, Machine Vision and Applications 13, 2001",
    project=fov_project,
    unproject=fov_unproject,
    max_field_deg=fov_max_field_deg,
    domain_problems=fov_domain_problems,
)
