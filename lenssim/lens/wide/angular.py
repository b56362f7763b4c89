"""The classical fisheye mappings r(θ), no coefficients: ``equidistant`` r = θ, ``equisolid``
r = 2·sin(θ/2), ``stereographic`` r = 2·tan(θ/2), ``orthographic_fisheye`` r = sin θ.

Source: the mappings as listed by J. Kannala, S. S. Brandt, "A Generic Camera Model and
Calibration Method for Conventional, Wide-Angle, and Fish-Eye Lenses", IEEE TPAMI 28(8), 2006
(r in units of the focal length). θ = atan2(‖(x, y)‖, z) is the ray's angle off the axis and
(mx, my) = r(θ)·(x, y)/‖(x, y)‖. ``equidistant`` is the Kannala–Brandt / OpenCV fisheye model
``fisheye`` with k1..k4 = 0 (COLMAP's SIMPLE_FISHEYE / FISHEYE).

    model                 valid ray            max field   valid point (r = ‖(mx, my)‖)
    equidistant           θ < π                360°        r < π
    equisolid             θ < π                360°        r < 2
    stereographic         θ < π                360°        every point
    orthographic_fisheye  θ < π/2 (z > 0)      180°        r <= 1

(θ < π: every ray but the backward axis, tested exactly as ‖(x, y)‖ > 0 or z > 0; the zero vector
is no ray.) The unprojections, closed forms of θ = r⁻¹:
equidistant (sin r·m/r, cos r); equisolid (√(1 − r²/4)·m, 1 − r²/2); stereographic
(m, 1 − r²/4)/(1 + r²/4); orthographic (m, √(1 − r²)), each a unit vector.
"""

from __future__ import annotations

import math

from lenssim.lens.wide.model import WideModel, coeffs, finite, inside_disk, off_backward_axis, ratio, sqrt0


def _radial_project(x, y, z, r_of_theta, hemisphere, xp):
    """(mx, my) = r(θ)·(x, y)/ρ; valid: z > 0 (``hemisphere``) or θ < π."""
    rho = xp.sqrt(x * x + y * y)
    s = ratio(r_of_theta(xp.atan2(rho, z), xp), rho, 1.0, xp)  # on the axis r/ρ -> r'(0)/z; x = y = 0 there
    return x * s, y * s, ((z > 0.0) & finite(rho)) if hemisphere else off_backward_axis(rho, z)


def equidistant_project(x, y, z, c, xp):
    """equidistant r = θ: camera rays -> (mx, my, valid)."""
    coeffs(c, 0)
    return _radial_project(x, y, z, lambda t, xp: t, False, xp)


def equidistant_unproject(mx, my, c, xp):
    """equidistant: normalized points -> unit rays (x, y, z, valid), valid for r < π."""
    coeffs(c, 0)
    r = xp.sqrt(mx * mx + my * my)
    s = ratio(xp.sin(r), r, 1.0, xp)
    return mx * s, my * s, xp.cos(r), (r < math.pi) & finite(r)


def equisolid_project(x, y, z, c, xp):
    """equisolid r = 2·sin(θ/2): camera rays -> (mx, my, valid)."""
    coeffs(c, 0)
    return _radial_project(x, y, z, lambda t, xp: 2.0 * xp.sin(0.5 * t), False, xp)


def equisolid_unproject(mx, my, c, xp):
    """equisolid: sin θ = r·√(1 − r²/4), cos θ = 1 − r²/2; valid for r < 2."""
    coeffs(c, 0)
    r2 = mx * mx + my * my
    s = sqrt0(1.0 - 0.25 * r2, xp)
    return mx * s, my * s, 1.0 - 0.5 * r2, (r2 < 4.0) & finite(r2)


def stereographic_project(x, y, z, c, xp):
    """stereographic r = 2·tan(θ/2): camera rays -> (mx, my, valid)."""
    coeffs(c, 0)
    return _radial_project(x, y, z, lambda t, xp: 2.0 * xp.tan(0.5 * t), False, xp)


def stereographic_unproject(mx, my, c, xp):
    """stereographic: with t² = r²/4, ray = (m, 1 − t²)/(1 + t²); every point is valid."""
    coeffs(c, 0)
    t2 = 0.25 * (mx * mx + my * my)
    inv = 1.0 / (1.0 + t2)
    return mx * inv, my * inv, (1.0 - t2) * inv, finite(t2)


def orthographic_project(x, y, z, c, xp):
    """orthographic_fisheye r = sin θ: camera rays -> (mx, my, valid), valid for z > 0."""
    coeffs(c, 0)
    return _radial_project(x, y, z, lambda t, xp: xp.sin(t), True, xp)


def orthographic_unproject(mx, my, c, xp):
    """orthographic_fisheye: ray = (mx, my, √(1 − r²)); valid for r <= 1."""
    coeffs(c, 0)
    r2 = mx * mx + my * my
    return mx, my, sqrt0(1.0 - r2, xp), inside_disk(r2, 1.0)


def _no_problems(c) -> list[tuple[str, str]]:
    coeffs(c, 0)
    return []


def _fixed_field(field_deg: float):
    def max_field_deg(c) -> float:
        coeffs(c, 0)
        return field_deg

    return max_field_deg


def _model(name, project, unproject, field_deg, mapping):
    return WideModel(
        name=name,
        params=(),
        citation=f"{mapping}; J. Kannala, S. S. Brandt, A Generic Camera Model and Calibration Method for "
        "Conventional, Wide-Angle, and Fish-Eye Lenses, IEEE TPAMI 28(8), 2006",
        project=project,
        unproject=unproject,
        max_field_deg=_fixed_field(field_deg),
        domain_problems=_no_problems,
    )


EQUIDISTANT = _model("equidistant", equidistant_project, equidistant_unproject, 360.0, "r = f·θ")
EQUISOLID = _model("equisolid", equisolid_project, equisolid_unproject, 360.0, "r = 2f·sin(θ/2)")
STEREOGRAPHIC = _model("stereographic", stereographic_project, stereographic_unproject, 360.0, "r = 2f·tan(θ/2)")
ORTHOGRAPHIC = _model("orthographic_fisheye", orthographic_project, orthographic_unproject, 180.0, "r = f·sin θ")
