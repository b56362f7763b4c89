"""Third-order (Seidel) aberration sums of a prescription from its paraxial marginal and chief rays.

Source: W. T. Welford, *Aberrations of Optical Systems* (Adam Hilger, 1986), the chapter on the
Seidel aberrations: the sums of a spherical refracting surface and the contribution of an
aspheric surface's fourth-order deformation. They are the expressions of rayoptics'
``parax.thirdorder`` too, which the tests compare against surface by surface.

With, at surface i, y and ȳ the marginal and chief ray heights, u and u' their slopes before and
after it (see :mod:`.paraxial`), n and n' the indices before and after, c the vertex curvature,
A = n·(u + y·c) and Ā = n·(ū + ȳ·c) the refraction invariants, H the Lagrange invariant and
Δ(x) = x' − x the change across the surface:

    S_I   = −A²·y·Δ(u/n)                         spherical aberration
    S_II  = −A·Ā·y·Δ(u/n)                        coma
    S_III = −Ā²·y·Δ(u/n)                         astigmatism
    S_IV  = −H²·c·Δ(1/n)                         Petzval curvature (H²·φ/(n·n'))
    S_V   = −Ā³·y·Δ(1/n²) + Ā·ȳ·c·(2·y·Ā − ȳ·A)·Δ(1/n)   distortion

An aspheric surface, sag z = c·r²/(1 + √(1 − (1+k)·c²·r²)) + A4·r⁴ + …, departs from its vertex
sphere by a·r⁴ to fourth order, a = k·c³/8 + A4, which adds (Welford)

    δS_I = 8·a·Δn·y⁴,  δS_II = δS_I·(ȳ/y),  δS_III = δS_I·(ȳ/y)²,  δS_IV = 0,  δS_V = δS_I·(ȳ/y)³

(A6 and higher are of higher order and do not enter).

Units: every S is in mm. Signs and normalisation: for the marginal ray of the pupil's edge and
the chief ray of the field's edge, the wavefront aberration coefficients are W040 = S_I/8,
W131 = S_II/2, W222 = S_III/2, W220 = (S_III + S_IV)/4, W311 = S_V/2 (mm), and S_I > 0 for
an undercorrected lens (a simple positive lens): its marginal ray meets the axis before the
paraxial focus, the longitudinal aberration being −S_I / (2·n'·u'²) (:func:`longitudinal_spherical_mm`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from lenssim.lenssystem.paraxial_ray import ParaxialRay, checked_indices, lagrange_invariant
from lenssim.lenssystem.prescription import Prescription

NAMES = ("S1", "S2", "S3", "S4", "S5")


@dataclasses.dataclass(frozen=True)
class SeidelSums:
    """The Seidel sums of a lens for one marginal and one chief ray (mm).

    spherical: the spherical-surface contributions, (N, 5), one row per surface, columns
        S_I … S_V. aspheric: the aspheric (conic and A4) contributions, (N, 5), zero rows for
        spherical surfaces. lagrange_invariant_mm: H of the two rays.
    """

    spherical: np.ndarray
    aspheric: np.ndarray
    lagrange_invariant_mm: float

    @property
    def per_surface(self) -> np.ndarray:
        """Each surface's total contribution, (N, 5)."""
        return self.spherical + self.aspheric

    @property
    def totals(self) -> np.ndarray:
        """S_I … S_V of the lens, (5,)."""
        return self.per_surface.sum(axis=0)


def seidel_sums(
    prescription: Prescription, indices: ArrayLike, marginal: ParaxialRay, chief: ParaxialRay
) -> SeidelSums:
    """The Seidel sums of ``prescription`` for the paraxial ``marginal`` and ``chief`` rays
    (:func:`.paraxial.marginal_ray`, :func:`.paraxial.chief_ray`), traced with the same
    ``indices``."""
    n = checked_indices(prescription, indices)
    n_before, n_after = n[:-1], n[1:]
    c = np.array([s.curvature_per_mm for s in prescription.surfaces])
    y, y_bar = marginal.y_mm, chief.y_mm
    u, u_after = marginal.nu[:-1] / n_before, marginal.nu[1:] / n_after
    u_bar = chief.nu[:-1] / n_before
    H = lagrange_invariant(marginal, chief)

    A = n_before * (u + y * c)
    A_bar = n_before * (u_bar + y_bar * c)
    delta_u_over_n = u_after / n_after - u / n_before
    delta_inv_n = 1.0 / n_after - 1.0 / n_before
    delta_inv_n2 = 1.0 / n_after**2 - 1.0 / n_before**2
    spherical = np.stack(
        [
            -(A**2) * y * delta_u_over_n,
            -A * A_bar * y * delta_u_over_n,
            -(A_bar**2) * y * delta_u_over_n,
            -(H**2) * c * delta_inv_n,
            -(A_bar**3) * y * delta_inv_n2 + A_bar * y_bar * c * (2.0 * y * A_bar - y_bar * A) * delta_inv_n,
        ],
        axis=1,
    )

    a = np.array(
        [s.conic * s.curvature_per_mm**3 / 8.0 + (s.aspheric[0] if s.aspheric else 0.0) for s in prescription.surfaces]
    )
    k8 = 8.0 * a * (n_after - n_before)  # δS = 8·a·Δn·y^(4−j)·ȳ^j, written without dividing by y
    aspheric = np.stack(
        [k8 * y**4, k8 * y**3 * y_bar, k8 * y**2 * y_bar**2, np.zeros_like(y), k8 * y * y_bar**3], axis=1
    )
    return SeidelSums(spherical, aspheric, H)


def wavefront_coefficients_mm(totals: Sequence[float]) -> dict[str, float]:
    """W040, W131, W222, W220, W311 (mm of wavefront at the pupil's and the field's edge) from
    S_I … S_V (see the module docstring); divide by the wavelength in mm for waves."""
    S1, S2, S3, S4, S5 = (float(v) for v in totals)
    return {"W040": S1 / 8, "W131": S2 / 2, "W222": S3 / 2, "W220": (S3 + S4) / 4, "W311": S5 / 2}


def longitudinal_spherical_mm(S1: float, marginal: ParaxialRay) -> float:
    """The third-order longitudinal spherical aberration (mm): where the real marginal ray meets
    the axis minus the paraxial image's z, −S_I / (2·n'·u'²), n'·u' the marginal ray's reduced
    slope in image space (< 0 for an undercorrected lens, S_I > 0). It grows as the square of
    the aperture."""
    nu_k = float(marginal.nu[-1])
    u_k = nu_k / float(marginal.indices[-1])
    return -S1 / (2.0 * nu_k * u_k)


def transverse_spherical_mm(S1: float, marginal: ParaxialRay) -> float:
    """The third-order transverse spherical aberration (mm) of the marginal ray at the paraxial
    image plane, S_I / (2·n'·u'), with the marginal ray's sign (it enters at y > 0)."""
    return S1 / (2.0 * float(marginal.nu[-1]))
