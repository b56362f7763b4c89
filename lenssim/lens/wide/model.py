"""The record of one wide-angle model (:class:`WideModel`) and the guards its kernels share.

Every kernel takes a camera-frame ray (x, y, z) (OpenCV frame: x right, y down, z forward; any
length, any direction) or a normalized image point (mx, my) (the model's point before K:
u = fx·mx + s·my + cx, v = fy·my + cy), the coefficients ``c`` (Python floats, in the order of
``WideModel.params``) and an array namespace ``xp`` (:mod:`lenssim.lens.xp`: numpy float64 or
Dr.Jit). Kernels use only arithmetic and the calls of ``xp``; no Python ``if`` on array values and
no data-dependent loops, so one formula runs on both. A kernel never raises on arrays: where a
ray or point is outside the model's domain, ``valid`` is False and the numbers returned there are
unspecified (finite where cheap). Divisions and square roots are guarded (no numpy warnings).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

#: Denominators at or below this are treated as zero (the house guard, see lenssim.lens.distortion).
TINY = 1e-300


@dataclasses.dataclass(frozen=True)
class WideModel:
    """One wide-angle / omnidirectional projection model.

    name:            the model's name in ``[lens.distortion]``.
    params:          coefficient names in storage order (also the scene keys).
    citation:        the paper (or tool) the formulas are from.
    project:         (x, y, z, c, xp) -> (mx, my, valid): normalized point of each ray; valid is a
                     boolean array, True where the ray is in the model's domain.
    unproject:       (mx, my, c, xp) -> (x, y, z, valid): unit ray of each normalized point; valid
                     True where the point is inside the model's image.
    max_field_deg:   (c) -> float: the full field 2·θmax (degrees) the model itself can project.
    domain_problems: (c) -> [(param, what is allowed), ...]: one entry per parameter outside its
                     domain; empty when all are fine.
    """

    name: str
    params: tuple[str, ...]
    citation: str
    project: Callable
    unproject: Callable
    max_field_deg: Callable
    domain_problems: Callable


def coeffs(c, n: int) -> tuple[float, ...]:
    """The ``n`` coefficients of ``c`` as Python floats (ValueError on a wrong count)."""
    if len(c) != n:
        raise ValueError(f"expected {n} coefficient(s), got {len(c)}")
    return tuple(float(v) for v in c)


def ratio(num, den, fallback, xp):
    """num / den where |den| > :data:`TINY`, else ``fallback`` (no division by zero is evaluated)."""
    safe = xp.abs(den) > TINY
    return xp.where(safe, num / xp.where(safe, den, 1.0), fallback)


def sqrt0(v, xp):
    """√max(v, 0): the square root of a radicand that is >= 0 on the model's domain."""
    return xp.sqrt(xp.maximum(v, 0.0))


def finite(v):
    """True where v is a finite number (False for NaN and ±inf), as an array comparison."""
    return (v > -math.inf) & (v < math.inf)


def inside_disk(r2, bound):
    """Points of the closed disk r² <= bound (``bound`` = inf: the whole plane); NaN and inf radii are outside."""
    return (r2 <= bound) & finite(r2)


def off_backward_axis(rho, z):
    """θ < π, exactly: a finite ray off the backward axis (not the zero vector); rho = ‖(x, y)‖."""
    return ((rho > 0.0) | (z > 0.0)) & finite(rho) & finite(z)


def cone_limit_deg(cos_theta_max: float) -> float:
    """The full field 2·θmax, degrees, of a valid cone cos θ > cos θmax."""
    return 2.0 * math.degrees(math.acos(min(1.0, max(-1.0, cos_theta_max))))


def outside(value: float, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False) -> bool:
    """True unless lo <= value <= hi (strict at an open end); NaN is outside."""
    above = value > lo if lo_open else value >= lo
    below = value < hi if hi_open else value <= hi
    return not (above and below)
