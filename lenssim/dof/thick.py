"""Defocus blur of a real lens to first order: the paraxial thick-lens blur disk.

A lens system (``camera.model = "lens"``) is characterised here by four paraxial numbers at
the primary (G) wavelength, taken from :mod:`lenssim.lenssystem.paraxial`: its EFL f, its
entrance-pupil diameter A (= f/N), the exit-pupil diameter and where its front principal
plane P lies relative to its entrance pupil EP. Depths z are camera-frame depths, measured
from the entrance pupil (the camera centre of a lens system, :mod:`lenssim.lenssystem.camera`),
as ``camera.focus_distance_m`` is.

The blur-disk diameter on the sensor of an on-axis point at depth z, the lens focused at z_f
(the object-space construction):

1. the rays from the point that pass the lens fill the entrance pupil, a disk of diameter A
   at depth 0 (paraxially, the stop's image: a ray passes the stop iff it aims into it);
2. they cross the focus plane (depth z_f) in a disk of diameter A·|z − z_f|/z (similar
   triangles with their apex at the point);
3. the lens images the focus plane sharply onto the sensor with the lateral magnification
   |m| = f/(s_f − f), s_f the focus plane's distance in front of P (Gauss's equation in air:
   1/s + 1/s′ = 1/f, m = −s′/s), and every ray through a point of that plane goes to its
   image, so the disk maps to a disk of diameter

       c = A·f·|z − z_f| / (z·(s_f − f)),      s_f = z_f + (z_P − z_EP)

   (z_P, z_EP in the lens frame, which runs towards the sensor, so z_P − z_EP > 0 when P
   lies behind the entrance pupil).

The entrance and the exit pupil are conjugate, with the pupil magnification
m_p = D_XP / D_EP (> 0: an erect image of the stop in both, as in every ordinary lens);
Gauss's equation for that pair gives z_P − z_EP = f·(1 − 1/m_p), hence s_f − f = z_f − f/m_p:

    c = A·f·|z − z_f| / (z·(z_f − f/m_p)).

A symmetric lens (m_p = 1, the entrance pupil in P) and the thin lens (pupils and principal
planes at the lens) give the thin-lens formula c = A·f·|z − z_f|/(z·(z_f − f))
(:func:`lenssim.camera.thinlens.circle_of_confusion`), which :func:`thin_lens_blur_m`
evaluates with the lens's EFL and f-number and z from the entrance pupil: what a user
predicts from the lens's nominal numbers. The two differ by the factor
(z_f − f)/(z_f − f/m_p): little for a double Gauss (m_p ≈ 1.07: 0.24 % at 1.4 m), more for a
telephoto (m_p < 1) or a retrofocus wide angle (m_p > 1) focused close. Focused at infinity
both give c = A·f/z. Neither holds the lens's aberrations (spherical aberration reshapes the
disk, and vignetting clips it off the axis): the measured blur shows those.

Units: metres (and nm for the wavelength).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.base.errors import UserError
from lenssim.camera import thinlens
from lenssim.lenssystem import paraxial


@dataclasses.dataclass(frozen=True)
class LensOptics:
    """The paraxial numbers of a focused lens system that its blur needs (metres).

    efl_m: f. entrance_pupil_diameter_m: A (= f/N at the set stop).
    exit_pupil_diameter_m: D_XP at the same stop.
    principal_offset_m: z_P − z_EP, how far the front principal plane lies behind the entrance
        pupil (towards the sensor; < 0 in front of it).
    wavelength_nm: where they were computed (the primary, G wavelength).
    """

    efl_m: float
    entrance_pupil_diameter_m: float
    exit_pupil_diameter_m: float
    principal_offset_m: float
    wavelength_nm: float

    @property
    def pupil_magnification(self) -> float:
        """m_p = D_XP / D_EP (see the module docstring)."""
        return self.exit_pupil_diameter_m / self.entrance_pupil_diameter_m

    @property
    def f_number(self) -> float:
        return self.efl_m / self.entrance_pupil_diameter_m

    def focus_plane_distance_m(self, focus_m: float) -> float:
        """s_f: the focus plane's distance in front of the front principal plane."""
        return float(focus_m) + self.principal_offset_m

    def blur_m(self, depth_m, focus_m):
        """c(z) (metres on the sensor) for depths ``depth_m`` (> 0; arrays broadcast)."""
        z = np.asarray(depth_m, np.float64)
        a, f = self.entrance_pupil_diameter_m, self.efl_m
        if math.isinf(focus_m):
            out = a * f / z
        else:
            out = a * f * np.abs(z - focus_m) / (z * (self.focus_plane_distance_m(focus_m) - f))
        return out if out.shape else float(out)

    def near_limit_m(self, focus_m: float, coc_m: float) -> float:
        """The nearest depth whose blur is ``coc_m``: c(z) = c solved for z < z_f,
        z = A·f·z_f / (A·f + c·(s_f − f)) (the thin-lens table's D_n when m_p = 1)."""
        af = self.entrance_pupil_diameter_m * self.efl_m
        if math.isinf(focus_m):
            return af / coc_m
        return af * focus_m / (af + coc_m * (self.focus_plane_distance_m(focus_m) - self.efl_m))

    def far_limit_m(self, focus_m: float, coc_m: float) -> float:
        """The farthest such depth, z = A·f·z_f / (A·f − c·(s_f − f)); inf when the
        denominator is ≤ 0 (focused at or beyond the hyperfocal distance)."""
        af = self.entrance_pupil_diameter_m * self.efl_m
        if math.isinf(focus_m):
            return math.inf
        den = af - coc_m * (self.focus_plane_distance_m(focus_m) - self.efl_m)
        return af * focus_m / den if den > 0 else math.inf


def thin_lens_blur_m(depth_m, efl_m: float, f_number: float, focus_m: float):
    """The thin-lens blur A·f·|z − z_f|/(z·(z_f − f)), A = f/N (A·f/z focused at infinity)."""

    if math.isinf(focus_m):
        z = np.asarray(depth_m, np.float64)
        out = efl_m / f_number * efl_m / z
        return out if out.shape else float(out)
    return thinlens.circle_of_confusion(depth_m, efl_m, f_number, focus_m)


def _optics(where: str, efl_mm, ep_z_mm, ep_d_mm, xp_d_mm, front_principal_mm, wavelength_nm) -> LensOptics:
    values = (efl_mm, ep_z_mm, ep_d_mm, xp_d_mm, front_principal_mm)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values) or not ep_d_mm > 0:
        raise UserError(
            f"{where}: the entrance or exit pupil lies at infinity (a telecentric lens): the DOF "
            "study measures depths from the entrance pupil and needs both pupils finite"
        )
    return LensOptics(
        efl_mm * 1e-3, ep_d_mm * 1e-3, xp_d_mm * 1e-3, (front_principal_mm - ep_z_mm) * 1e-3, float(wavelength_nm)
    )


def from_lens(lens) -> LensOptics:
    """The optics of a :class:`lenssim.lenssystem.camera.LensSystemCamera` at its primary
    wavelength and set stop (:func:`lenssim.lenssystem.paraxial.cardinal_points`, ``pupils``)."""

    p = lens.prescription
    n = np.array(p.indices(lens.primary_nm))
    cardinal = paraxial.cardinal_points(p, n)
    entrance, exit_ = paraxial.pupils(p, n, stop_semi_diameter_mm=lens.stop_radius_mm)
    return _optics(
        p.source or p.name or "lens",
        cardinal.efl_mm,
        entrance.position_z_mm,
        entrance.diameter_mm,
        exit_.diameter_mm,
        cardinal.front_principal_z_mm,
        lens.primary_nm,
    )


def from_truth(system: dict, where: str = "truth") -> LensOptics:
    """The optics from a frame truth's ``lens.system`` entry: its primary (G) paraxial table."""
    try:
        tables = system["paraxial"]
        table = tables["G"] if "G" in tables else list(tables.values())[1]
        return _optics(
            where,
            table["efl_mm"],
            table["entrance_pupil"]["position_mm"],
            table["entrance_pupil"]["diameter_mm"],
            table["exit_pupil"]["diameter_mm"],
            table["principal_planes"]["front_mm"],
            table["wavelength_nm"],
        )
    except (KeyError, IndexError, TypeError):
        raise UserError(f"{where}: lens.system.paraxial: no primary (G) paraxial table") from None
