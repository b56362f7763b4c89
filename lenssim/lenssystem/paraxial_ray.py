"""A paraxial ray through a prescription (its heights at the vertex planes and its reduced
slopes), and the Lagrange invariant of two such rays.

:func:`lenssim.lenssystem.paraxial.trace` traces them (the y–nu trace and its sign conventions:
:mod:`.paraxial`); :mod:`.seidel` sums the third-order aberrations along them. Millimetres, the
lens frame of :mod:`lenssim.lenssystem`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from lenssim.lenssystem.prescription import Prescription

#: A ray segment meeting the axis farther than this (mm) from its vertex counts as parallel to it.
PARALLEL_MM = 1e12


@dataclasses.dataclass(frozen=True)
class ParaxialRay:
    """A paraxial ray through a prescription of N surfaces.

    y_mm: the ray's height at each surface's vertex plane (N,), mm.
    nu: the reduced slope n·u in each medium (N + 1,): nu[0] in object space, nu[i + 1] after
        surface i, nu[N] in image space.
    indices: the media's indices (N + 1,), as given.
    vertex_z_mm: each surface's vertex z (N,), lens frame.
    """

    y_mm: np.ndarray
    nu: np.ndarray
    indices: np.ndarray
    vertex_z_mm: np.ndarray

    @property
    def u(self) -> np.ndarray:
        """The slope dy/dz in each medium (N + 1,)."""
        return self.nu / self.indices

    def height_at(self, z_mm: float, medium: int = -1) -> float:
        """The height (mm) of the ray's straight segment in ``medium`` (0 = object space, −1 =
        image space) at the plane ``z_mm`` (lens frame; may lie outside the segment: the
        segment's extension)."""
        medium = medium % (len(self.y_mm) + 1)
        anchor = medium - 1 if medium > 0 else 0  # the segment's end at a vertex
        return float(self.y_mm[anchor] + (z_mm - self.vertex_z_mm[anchor]) * self.u[medium])

    def axis_crossing_z_mm(self, medium: int = -1) -> float:
        """z (lens frame) where the segment in ``medium`` (or its extension) meets the axis;
        ±inf for a segment parallel to the axis (farther than :data:`PARALLEL_MM`): +inf when
        it would meet the axis downstream, −inf upstream (+inf for u = 0)."""
        medium = medium % (len(self.y_mm) + 1)
        anchor = medium - 1 if medium > 0 else 0
        u, y = self.u[medium], self.y_mm[anchor]
        if abs(y) >= PARALLEL_MM * abs(u):  # also u == 0
            return math.inf if y * u <= 0 else -math.inf
        return float(self.vertex_z_mm[anchor] - y / u)


def lagrange_invariant(marginal: ParaxialRay, chief: ParaxialRay) -> float:
    """H = n·(ū·y − u·ȳ) (mm), evaluated in object space at the first vertex plane; the same at
    every surface."""
    return float(chief.nu[0] * marginal.y_mm[0] - marginal.nu[0] * chief.y_mm[0])


def checked_indices(prescription: Prescription, indices: ArrayLike) -> np.ndarray:
    """``indices`` as a float64 array, checked to hold one index per medium (len(surfaces) + 1)."""
    n = np.asarray(indices, dtype=np.float64)
    if n.shape != (len(prescription.surfaces) + 1,):
        raise ValueError(
            f"indices: need {len(prescription.surfaces) + 1} (object space, then after each surface), "
            f"got shape {n.shape}"
        )
    return n
