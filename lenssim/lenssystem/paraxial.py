"""First-order (paraxial) optics of a prescription at one wavelength: the y–nu ray trace,
cardinal points, pupils, f-numbers, conjugates, the Lagrange invariant and the Petzval sum.

Every function takes the prescription's geometry and ``indices``, the per-medium refractive
indices at the wavelength of interest (``Prescription.indices(λ)``: the object space, then the
medium after each surface; len(surfaces) + 1), so that nothing here depends on the glass
catalog. :func:`paraxial_summary` is the one entry that evaluates the indices itself; it gives
the keys of the truth's ``lens.system.paraxial``. Third-order aberrations: :mod:`.seidel`.

Units and frames (see :mod:`lenssim.lenssystem`): millimetres; the lens frame's z runs along the
axis in the direction light travels, z = 0 at the first vertex, so every ``*_z_mm`` below is a
position in that frame and the object space is z < 0. Indices are air-relative.

The y–nu trace (Smith, *Modern Optical Engineering*, 4th ed., ch. 2; Welford, *Aberrations of
Optical Systems*, 1986, ch. 2): a paraxial ray is its height y at each vertex plane and its
reduced slope nu = n·u in each medium (u = dy/dz, > 0 for a ray rising towards +z);

    refraction at surface i:  nu_{i+1} = nu_i − y_i·φ_i,   φ_i = (n_{i+1} − n_i)·c_i   (1/mm)
    transfer to surface i+1:  y_{i+1}  = y_i + t_i·nu_{i+1}/n_{i+1}

(c_i = 1/R_i, t_i the thickness after surface i). Only the vertex curvature enters: conic and
aspheric terms are of higher order (they appear in :mod:`.seidel`).

The two rays that define the first-order data: the marginal ray, from the axial object point
through the edge of the stop (height ``stop_semi_diameter_mm`` there, > 0), and the chief ray,
through the centre of the stop, whose object-space slope is ū = tan(field angle) (> 0: the
object point lies below the axis, its image, for an ordinary lens, above). The Lagrange
invariant is then H = n·(ū·y − u·ȳ), the same in every medium, > 0 for a positive field.
The ray (:class:`.paraxial_ray.ParaxialRay`) and H (:func:`.paraxial_ray.lagrange_invariant`)
are :mod:`.paraxial_ray`'s.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lenssim.base.errors import ConfigError, UserError
from lenssim.lenssystem import seidel
from lenssim.lenssystem.paraxial_ray import ParaxialRay, checked_indices
from lenssim.lenssystem.prescription import Prescription


# ----------------------------------------------------------------------------- the y–nu trace
def surface_powers(prescription: Prescription, indices: ArrayLike) -> np.ndarray:
    """The refracting power φ_i = (n_{i+1} − n_i)·c_i of each surface (1/mm, (N,))."""
    n = checked_indices(prescription, indices)
    c = np.array([s.curvature_per_mm for s in prescription.surfaces])
    return (n[1:] - n[:-1]) * c


def trace(prescription: Prescription, indices: ArrayLike, y0_mm: float, nu0: float) -> ParaxialRay:
    """The y–nu trace of the ray of height ``y0_mm`` at the first vertex plane (z = 0) and reduced
    slope ``nu0`` = n_0·u_0 in object space, through every surface (see the module docstring)."""
    n = checked_indices(prescription, indices)
    phi = surface_powers(prescription, n)
    t = np.array([s.thickness_mm for s in prescription.surfaces])
    count = len(prescription.surfaces)
    y, nu = np.zeros(count), np.zeros(count + 1)
    y[0], nu[0] = y0_mm, nu0
    for i in range(count):
        nu[i + 1] = nu[i] - y[i] * phi[i]
        if i + 1 < count:
            y[i + 1] = y[i] + t[i] * nu[i + 1] / n[i + 1]
    return ParaxialRay(y, nu, n, np.array(prescription.vertex_z_mm()))


def system_matrix(prescription: Prescription, indices: ArrayLike) -> np.ndarray:
    """The 2×2 matrix [[A, B], [C, D]] that maps (y, nu) at the first vertex plane, object side,
    to (y, nu) at the last vertex plane, image side (after the last refraction). Its
    determinant is 1; the system's power is φ = −C."""
    p = trace(prescription, indices, 1.0, 0.0)
    q = trace(prescription, indices, 0.0, 1.0)
    return np.array([[p.y_mm[-1], q.y_mm[-1]], [p.nu[-1], q.nu[-1]]])


# ----------------------------------------------------------------------------- cardinal points
@dataclasses.dataclass(frozen=True)
class CardinalPoints:
    """Gaussian constants of the lens (mm; ``*_z_mm`` in the lens frame).

    power_per_mm: φ (1/mm). efl_mm: the equivalent (air-relative) focal length 1/φ; the focal
        lengths proper are f = n_0/φ (object side) and f' = n_k/φ (image side).
    bfl_mm: back focal length, last vertex → rear focal point (> 0 when F' lies behind it).
    ffl_mm: front focal length, front focal point → first vertex (> 0 when F lies in front of
        the lens), so that front_focal_z_mm = −ffl_mm.
    rear_focal_z_mm, front_focal_z_mm: F' and F. rear_principal_z_mm, front_principal_z_mm: the
        principal planes P' (= F' − f') and P (= F + f).
    """

    power_per_mm: float
    efl_mm: float
    bfl_mm: float
    ffl_mm: float
    front_focal_z_mm: float
    rear_focal_z_mm: float
    front_principal_z_mm: float
    rear_principal_z_mm: float


def cardinal_points(prescription: Prescription, indices: ArrayLike) -> CardinalPoints:
    """The focal and principal points (see :class:`CardinalPoints`). Raises UserError for an
    afocal lens (φ = 0)."""
    n = checked_indices(prescription, indices)
    (A, _B), (C, D) = system_matrix(prescription, n)
    phi = -C
    if abs(phi) < 1e-12:
        raise UserError(f"{_name(prescription)}: the lens is afocal (paraxial power 0); a camera lens must focus")
    z_last = prescription.vertex_z_mm()[-1]
    n0, nk = n[0], n[-1]
    bfl = nk * A / phi
    front_focal_z = -n0 * D / phi
    return CardinalPoints(
        power_per_mm=float(phi),
        efl_mm=float(1.0 / phi),
        bfl_mm=float(bfl),
        ffl_mm=float(-front_focal_z),
        front_focal_z_mm=float(front_focal_z),
        rear_focal_z_mm=float(z_last + bfl),
        front_principal_z_mm=float(front_focal_z + n0 / phi),
        rear_principal_z_mm=float(z_last + bfl - nk / phi),
    )


# ----------------------------------------------------------------------------- marginal and chief rays
def stop_semi_diameter(prescription: Prescription, stop_semi_diameter_mm: float | None = None) -> float:
    """The stop's semi-diameter in use (mm): ``stop_semi_diameter_mm`` when given (> 0; a
    stopped-down iris), else the stop surface's clear semi-diameter."""
    if stop_semi_diameter_mm is None:
        return float(prescription.surfaces[prescription.stop_index].semi_diameter_mm)
    if not (stop_semi_diameter_mm > 0 and math.isfinite(stop_semi_diameter_mm)):
        raise UserError(
            f"{_name(prescription)}: stop semi-diameter must be a finite number > 0 mm (got {stop_semi_diameter_mm!r})"
        )
    return float(stop_semi_diameter_mm)


def marginal_ray(
    prescription: Prescription,
    indices: ArrayLike,
    *,
    object_distance_mm: float = math.inf,
    stop_semi_diameter_mm: float | None = None,
) -> ParaxialRay:
    """The marginal ray: from the axial object point at z = −``object_distance_mm`` (mm in front
    of the first vertex, > 0; inf: parallel to the axis) through the edge of the stop, height
    +``stop_semi_diameter_mm`` there (default: the stop surface's clear semi-diameter)."""
    n = checked_indices(prescription, indices)
    d = _object_distance(prescription, object_distance_mm)
    r_stop = stop_semi_diameter(prescription, stop_semi_diameter_mm)
    s = prescription.stop_index
    p_s = trace(prescription, n, 1.0, 0.0).y_mm[s]
    q_s = trace(prescription, n, 0.0, 1.0).y_mm[s]
    if math.isinf(d):
        if abs(p_s) < 1e-12:
            raise UserError(
                f"{_name(prescription)}: the stop lies at the front group's focal point: the entrance "
                "pupil is at infinity and the stop does not bound an axial beam from infinity"
            )
        return trace(prescription, n, r_stop / p_s, 0.0)
    denominator = d * p_s + n[0] * q_s  # stop height of the ray of unit object-space slope u0
    if abs(denominator) < 1e-12 * max(1.0, d):
        raise UserError(f"{_name(prescription)}: the object at {d:g} mm lies in the entrance pupil's plane")
    u0 = r_stop / denominator
    return trace(prescription, n, u0 * d, n[0] * u0)


def chief_ray(prescription: Prescription, indices: ArrayLike, *, field_slope: float = 1.0) -> ParaxialRay:
    """The chief ray: through the centre of the stop with object-space slope ū = ``field_slope``
    (tan of the field angle; > 0: see the module docstring). It does not depend on the object
    distance; scale it linearly for another field."""
    n = checked_indices(prescription, indices)
    s = prescription.stop_index
    p_s = trace(prescription, n, 1.0, 0.0).y_mm[s]
    q_s = trace(prescription, n, 0.0, 1.0).y_mm[s]
    if abs(p_s) < 1e-12:
        raise UserError(
            f"{_name(prescription)}: the stop lies at the front group's focal point: the entrance "
            "pupil is at infinity (object-space telecentric), no chief ray of finite slope"
        )
    nu0 = n[0] * field_slope
    return trace(prescription, n, -nu0 * q_s / p_s, nu0)


# ----------------------------------------------------------------------------- pupils
@dataclasses.dataclass(frozen=True)
class Pupil:
    """A pupil: the paraxial image of the stop. position_z_mm: its plane in the lens frame (±inf
    when the stop is imaged to infinity); diameter_mm: its diameter (inf then)."""

    position_z_mm: float
    diameter_mm: float

    def truth(self) -> dict[str, float]:
        return {"position_mm": self.position_z_mm, "diameter_mm": self.diameter_mm}


def pupils(
    prescription: Prescription, indices: ArrayLike, *, stop_semi_diameter_mm: float | None = None
) -> tuple[Pupil, Pupil]:
    """The entrance and the exit pupil (the stop imaged through the surfaces before it, seen from
    object space, and through those after it, seen from image space): where the chief ray (or
    its extension) meets the axis in object and image space, of the diameter twice the marginal
    ray's height there (which does not depend on the object distance)."""
    n = checked_indices(prescription, indices)
    chief = chief_ray(prescription, n)
    marginal = marginal_ray(prescription, n, stop_semi_diameter_mm=stop_semi_diameter_mm)
    out = []
    for medium in (0, -1):
        z = chief.axis_crossing_z_mm(medium)
        if math.isinf(z):
            out.append(Pupil(math.inf, math.inf))
        else:
            out.append(Pupil(z, 2.0 * abs(marginal.height_at(z, medium))))
    return out[0], out[1]


def pupil_magnification(prescription: Prescription, indices: ArrayLike) -> float:
    """The paraxial pupil magnification m_p: the signed ratio of the marginal ray's heights at
    the exit and the entrance pupil (> 0 for an erect image of the stop in both; |m_p| =
    exit-pupil diameter / entrance-pupil diameter)."""
    n = checked_indices(prescription, indices)
    chief, marginal = chief_ray(prescription, n), marginal_ray(prescription, n)
    z_en, z_ex = chief.axis_crossing_z_mm(0), chief.axis_crossing_z_mm(-1)
    if math.isinf(z_ex):
        return math.inf
    return marginal.height_at(z_ex, -1) / marginal.height_at(z_en, 0)


# ----------------------------------------------------------------------------- f-numbers and conjugates
def f_number(prescription: Prescription, indices: ArrayLike, *, stop_semi_diameter_mm: float | None = None) -> float:
    """The paraxial f-number EFL / EPD (infinite conjugate; EPD the entrance-pupil diameter)."""
    entrance, _ = pupils(prescription, indices, stop_semi_diameter_mm=stop_semi_diameter_mm)
    return abs(cardinal_points(prescription, indices).efl_mm) / entrance.diameter_mm


def working_f_number(
    prescription: Prescription,
    indices: ArrayLike,
    *,
    object_distance_mm: float = math.inf,
    stop_semi_diameter_mm: float | None = None,
) -> float:
    """The working f-number 1 / (2·n'·|u'|) of the marginal ray in image space, for the object at
    ``object_distance_mm`` (inf: equals :func:`f_number` in air); inf when the image is at
    infinity."""
    ray = marginal_ray(
        prescription, indices, object_distance_mm=object_distance_mm, stop_semi_diameter_mm=stop_semi_diameter_mm
    )
    nu_k = abs(ray.nu[-1])
    return math.inf if nu_k == 0 else float(1.0 / (2.0 * nu_k))


@dataclasses.dataclass(frozen=True)
class Conjugate:
    """The paraxial image of the object plane z = −object_distance_mm.

    image_z_mm: the image plane (lens frame; ±inf when the object lies at the front focal
        point; a virtual image lies before the last vertex). magnification: the lateral
        magnification m = n_0·u_0 / (n_k·u_k) of the marginal ray (0 for an object at infinity;
        < 0 for an inverted real image).
    """

    object_distance_mm: float
    image_z_mm: float
    magnification: float


def conjugate(prescription: Prescription, indices: ArrayLike, object_distance_mm: float = math.inf) -> Conjugate:
    """The paraxial image of the axial object point ``object_distance_mm`` (mm in front of the
    first vertex, > 0; inf) and its lateral magnification."""
    ray = marginal_ray(prescription, indices, object_distance_mm=object_distance_mm)
    z_image = ray.axis_crossing_z_mm(-1)
    if ray.nu[-1] == 0:
        m = math.inf
    else:
        m = float(ray.nu[0] / ray.nu[-1])
    return Conjugate(float(object_distance_mm), z_image, m)


def object_distance_for_image(prescription: Prescription, indices: ArrayLike, image_z_mm: float) -> float:
    """The object distance (mm in front of the first vertex; inf when ``image_z_mm`` is the rear
    focal point; negative for a virtual object, behind the first vertex) whose paraxial image
    lies at the plane ``image_z_mm`` (lens frame), e.g. the sensor's."""
    n = checked_indices(prescription, indices)
    (A, B), (C, D) = system_matrix(prescription, n)
    t = image_z_mm - prescription.vertex_z_mm()[-1]
    # image height y' = (A + t·C/n_k)·y0 + (B + t·D/n_k)·nu0; for the ray y0 = u0·d, nu0 = n0·u0 to
    # meet the axis there: (A + t·C/n_k)·d + (B + t·D/n_k)·n0 = 0.
    a = A + t * C / n[-1]
    b = (B + t * D / n[-1]) * n[0]
    if a == 0:
        return math.inf
    return float(-b / a)


def chief_ray_scale_mm(prescription: Prescription, indices: ArrayLike, plane_z_mm: float) -> float:
    """The height (mm) at the image-space plane ``plane_z_mm`` of the chief ray of unit
    object-space slope: the paraxial image height at that plane is this times tan(field angle)
    (measured from the entrance pupil). With the plane at the rear focal point it is the EFL
    (times n_0); at a focused sensor it is the focal length of the camera's paraxial K."""
    return chief_ray(prescription, indices).height_at(plane_z_mm, -1)


def stop_semi_diameter_for_f_number(
    prescription: Prescription,
    indices: ArrayLike,
    f_number_value: float,
    *,
    source: str | None = None,
    key: str = "camera.f_number",
) -> float:
    """The stop semi-diameter (mm) that makes the paraxial f-number EFL/EPD equal
    ``f_number_value``. Raises ConfigError(``source``, ``key``) when that needs a stop wider
    than the stop surface's clear semi-diameter (the lens's full aperture)."""
    n = checked_indices(prescription, indices)
    if not (f_number_value > 0 and math.isfinite(f_number_value)):
        raise ConfigError(source, key, f"must be a finite number > 0 (got {f_number_value!r})")
    full = stop_semi_diameter(prescription)
    wide_open = f_number(prescription, n)
    # the EPD is proportional to the stop's semi-diameter, so N is inversely proportional to it
    needed = full * wide_open / f_number_value
    if needed > full * (1 + 1e-9):
        raise ConfigError(
            source,
            key,
            f"f/{f_number_value:g} is faster than {_name(prescription)} opens "
            f"(allowed: >= {wide_open:.4g}, its full aperture)",
        )
    return float(min(needed, full))


# ----------------------------------------------------------------------------- field curvature
def petzval_sum_per_mm(prescription: Prescription, indices: ArrayLike) -> float:
    """The Petzval sum Σ φ_i / (n_i·n_i') (1/mm), n_i, n_i' the indices before and after surface
    i; times H² it is the Seidel sum S_IV (Welford 1986; :mod:`.seidel`)."""
    n = checked_indices(prescription, indices)
    return float(np.sum(surface_powers(prescription, n) / (n[:-1] * n[1:])))


def petzval_radius_mm(prescription: Prescription, indices: ArrayLike) -> float:
    """The radius of the Petzval surface, −1 / (n_k·Σ φ/(n·n')) (mm; < 0, concave towards the
    lens, for a positive lens: −n·f for a thin lens in air; inf for a flat Petzval surface)."""
    n = checked_indices(prescription, indices)
    total = petzval_sum_per_mm(prescription, n)
    return math.inf if total == 0 else float(-1.0 / (n[-1] * total))


# ----------------------------------------------------------------------------- the summary
def paraxial_summary(
    prescription: Prescription,
    wavelength_nm: float,
    *,
    stop_semi_diameter_mm: float | None = None,
    object_distance_mm: float | None = None,
    sensor_z_mm: float | None = None,
    field_angle_deg: float | None = None,
    image_height_mm: float | None = None,
) -> dict[str, Any]:
    """The paraxial table of the truth's ``lens.system.paraxial`` at ``wavelength_nm`` (nm).

    stop_semi_diameter_mm: the iris (default the stop's clear semi-diameter; see
        :func:`stop_semi_diameter_for_f_number`).
    object_distance_mm / sensor_z_mm: the conjugate for ``working_f_number`` and the Seidel
        sums: the object distance (mm in front of the first vertex, > 0, inf), or the sensor
        plane (lens frame), whose conjugate object is then used; at most one; default infinity.
    field_angle_deg / image_height_mm: the field of the Seidel sums' chief ray: its
        object-space angle (degrees, measured at the entrance pupil) or its paraxial image
        height (mm) at the sensor plane (``sensor_z_mm``, else the paraxial image plane); at
        most one; default 20°.

    Keys (floats; lengths mm, positions z in the lens frame; inf where a pupil lies at
    infinity): efl_mm, bfl_mm, f_number (EFL/EPD), working_f_number, entrance_pupil and
    exit_pupil {position_mm, diameter_mm}, principal_planes {front_mm, rear_mm},
    petzval_sum_per_mm, seidel {S1 … S5 (mm, totals; :mod:`.seidel`), field_angle_deg},
    wavelength_nm.
    """

    if object_distance_mm is not None and sensor_z_mm is not None:
        raise ValueError("give object_distance_mm or sensor_z_mm, not both")
    if field_angle_deg is not None and image_height_mm is not None:
        raise ValueError("give field_angle_deg or image_height_mm, not both")
    n = np.array(prescription.indices(float(wavelength_nm)))
    cardinal = cardinal_points(prescription, n)
    if sensor_z_mm is not None:
        distance = object_distance_for_image(prescription, n, float(sensor_z_mm))
        if not distance > 0:
            raise UserError(
                f"{_name(prescription)}: the sensor at z = {sensor_z_mm:g} mm is conjugate to no real "
                f"object (object distance {distance:g} mm); it must lie behind the rear focal point "
                f"at z = {cardinal.rear_focal_z_mm:.4g} mm"
            )
    else:
        distance = math.inf if object_distance_mm is None else float(object_distance_mm)
    entrance, exit_ = pupils(prescription, n, stop_semi_diameter_mm=stop_semi_diameter_mm)
    marginal = marginal_ray(prescription, n, object_distance_mm=distance, stop_semi_diameter_mm=stop_semi_diameter_mm)
    chief = chief_ray(prescription, n)
    if image_height_mm is not None:
        plane = float(sensor_z_mm) if sensor_z_mm is not None else marginal.axis_crossing_z_mm(-1)
        slope = float(image_height_mm) / chief.height_at(plane, -1)
    else:
        slope = math.tan(math.radians(20.0 if field_angle_deg is None else float(field_angle_deg)))
    chief = chief_ray(prescription, n, field_slope=slope)
    sums = seidel.seidel_sums(prescription, n, marginal, chief).totals
    return {
        "efl_mm": cardinal.efl_mm,
        "bfl_mm": cardinal.bfl_mm,
        "f_number": abs(cardinal.efl_mm) / entrance.diameter_mm,
        "working_f_number": working_f_number(
            prescription, n, object_distance_mm=distance, stop_semi_diameter_mm=stop_semi_diameter_mm
        ),
        "entrance_pupil": entrance.truth(),
        "exit_pupil": exit_.truth(),
        "principal_planes": {"front_mm": cardinal.front_principal_z_mm, "rear_mm": cardinal.rear_principal_z_mm},
        "petzval_sum_per_mm": petzval_sum_per_mm(prescription, n),
        "seidel": {
            **{f"S{i + 1}": float(v) for i, v in enumerate(sums)},
            "field_angle_deg": math.degrees(math.atan(slope)),
        },
        "wavelength_nm": float(wavelength_nm),
    }


# ----------------------------------------------------------------------------- helpers
def _object_distance(prescription: Prescription, object_distance_mm: float) -> float:
    d = float(object_distance_mm)
    if not d > 0:
        raise UserError(
            f"{_name(prescription)}: object distance must be > 0 mm in front of the first vertex, "
            f"or inf (got {object_distance_mm!r})"
        )
    return d


def _name(prescription: Prescription) -> str:
    return prescription.source or prescription.name or "lens"
