"""The numbers behind ``lenssim lens plot``: ray fans, spots, distortion, relative illumination,
longitudinal colour and a geometric MTF of a lens set up as the renderer sets it up.

Every function takes a :class:`lenssim.lenssystem.camera.LensSystemCamera` (the prescription
stopped down and focused by :func:`lenssim.lenssystem.camera.focus_lens`, the same set-up a
render uses; :func:`setup` makes one without a sensor) and works in float64 numpy with the
real-ray trace of :mod:`lenssim.lenssystem.trace`.

Conventions (besides those of :mod:`lenssim.lenssystem`: mm, nm, the lens frame):

- A *field* is the object-space angle θ (degrees, ≥ 0) of its chief ray at the entrance pupil,
  in the meridional y–z plane: the object-space rays of field θ travel along (0, sin θ, cos θ)
  (an object at infinity), or leave the object point (0, −d·tan θ, z_EP − d) of the in-focus
  plane d = ``focus_distance_mm`` in front of the entrance pupil (below the axis). Its image
  lies at y > 0 on the sensor, as the paraxial chief ray of :mod:`lenssim.lenssystem.paraxial`
  (slope ū = tan θ > 0) has it.
- *Tangential* is the meridional (y) direction, *sagittal* x.
- The chief ray is aimed with real rays at the centre of the stop (secant iterations);
  a beam is a square lattice of rays through the entrance-pupil plane around the chief ray's
  crossing, wide enough that the rays the lens passes (its semi-diameters, the stop at
  ``stop_radius_mm``, the blades) lie inside it: the passing rays are the beam, vignetting and
  all (:func:`beam`). Spots and ray fans are taken on the focused sensor plane ``sensor_z_mm``.
- The paraxial image height at the sensor is S·tan θ, S =
  :func:`lenssim.lenssystem.paraxial.chief_ray_scale_mm` (the focal length of the camera's
  paraxial K, in mm).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lenssim.lens.xp import NP
from lenssim.lenssystem import chief, paraxial, pupil
from lenssim.lenssystem.camera import LensSystemCamera, focus_lens
from lenssim.lenssystem.prescription import Prescription
from lenssim.lenssystem.trace import sag, trace_numpy, trace_surfaces

#: The camera's default R, G, B wavelengths (scene key camera.wavelengths_nm), nm.
CHANNEL_WAVELENGTHS_NM = (610.0, 550.0, 465.0)
#: Fields of the spot diagrams, ray fans and MTF curves, as fractions of the full field.
FIELD_FRACTIONS = (0.0, 0.7, 1.0)
#: The largest default full field, degrees (:func:`full_field_deg`).
FIELD_CAP_DEG = 45.0
#: What :func:`full_field_deg` is, for reports.
FIELD_FROM = (
    f"the largest field whose real chief rays pass every semi-diameter at every wavelength, at most {FIELD_CAP_DEG:g}°"
)
#: The wavelength range of the longitudinal-colour curve, nm.
COLOUR_RANGE_NM = (450.0, 700.0)

_OPEN = 1e6  # semi-diameter of the "opened" surfaces used to aim rays (mm)


def setup(
    prescription: Prescription,
    *,
    f_number: float | None = None,
    focus_m: float | None = None,
    wavelengths_nm=CHANNEL_WAVELENGTHS_NM,
    blades: int = 0,
    rotation_rad: float = 0.0,
) -> LensSystemCamera:
    """``prescription`` stopped down to ``f_number`` (None: wide open) and focused at
    ``focus_m`` (m from the entrance pupil; None: infinity) by the renderer's own
    :func:`~lenssim.lenssystem.camera.focus_lens`, for a nominal one-pixel sensor (its pupil
    bounds are not used here). Raises ConfigError as a scene would (``camera.f_number``,
    ``camera.focus_distance_m``, ``camera.lens_file``)."""
    return focus_lens(
        prescription, wavelengths_nm, f_number, focus_m, 1, 1, (1e-6, 1e-6), (0.0, 0.0), blades, rotation_rad
    )


def _wavelength(lens: LensSystemCamera, wavelength_nm: float | None) -> float:
    return lens.primary_nm if wavelength_nm is None else float(wavelength_nm)


def _finite_focus(lens: LensSystemCamera) -> bool:
    return math.isfinite(lens.focus_distance_mm)


def entrance_pupil_radius_mm(lens: LensSystemCamera) -> float:
    """EFL / (2N): the paraxial entrance-pupil radius at the set f-number (mm)."""
    return lens.efl_mm / (2.0 * lens.f_number)


# ----------------------------------------------------------------------------- object-space rays
def field_sources(lens: LensSystemCamera, angles_deg):
    """(points, directions) of the fields ``angles_deg``, as
    :func:`lenssim.lenssystem.chief.chief_rays` and :func:`lenssim.lenssystem.spot.spot_centroids`
    take them: the object points (N, 3) of the in-focus plane and None, or None and the
    directions (N, 3) of an object at infinity."""
    theta = np.radians(np.atleast_1d(np.asarray(angles_deg, np.float64)))
    if _finite_focus(lens):
        d = lens.focus_distance_mm
        points = np.column_stack(
            [np.zeros(len(theta)), -d * np.tan(theta), np.full(len(theta), lens.entrance_pupil_z_mm - d)]
        )
        return points, None
    return None, np.column_stack([np.zeros(len(theta)), np.sin(theta), np.cos(theta)])


def object_rays(lens: LensSystemCamera, angle_deg, a_mm, b_mm) -> tuple[np.ndarray, np.ndarray]:
    """(origins, directions), (N, 3): the object-space rays of field ``angle_deg`` (one angle, or
    one per ray) through the points (a, b) of the entrance-pupil plane z = z_EP (for an object at
    infinity starting on the plane :func:`lenssim.lenssystem.chief.start_z_mm`)."""
    a = np.atleast_1d(np.asarray(a_mm, np.float64))
    b = np.atleast_1d(np.asarray(b_mm, np.float64))
    theta = np.radians(np.broadcast_to(np.asarray(angle_deg, np.float64), a.shape))
    ep = lens.entrance_pupil_z_mm
    if _finite_focus(lens):
        d = lens.focus_distance_mm
        rise = d * np.tan(theta)
        origins = np.column_stack([np.zeros(len(a)), -rise, np.full(len(a), ep - d)])
        return origins, np.column_stack([a, b + rise, np.full(len(a), d)])
    start_z = chief.start_z_mm(lens.prescription)  # in front of the first surface's rim
    s, c = np.sin(theta), np.cos(theta)
    t = (ep - start_z) / c
    origins = np.column_stack([a, b - t * s, np.full(len(a), start_z)])
    return origins, np.column_stack([np.zeros(len(a)), s, c])


def _opened(prescription: Prescription, count: int) -> Prescription:
    """The first ``count`` surfaces with their semi-diameters opened (for aiming)."""
    surfaces = tuple(dataclasses.replace(s, semi_diameter_mm=_OPEN) for s in prescription.surfaces[:count])
    return dataclasses.replace(prescription, surfaces=surfaces)


def chief_ray_offsets_mm(lens: LensSystemCamera, angles_deg, wavelength_nm: float | None = None) -> np.ndarray:
    """b (mm) for each field angle: where its real chief ray crosses the entrance-pupil plane
    (:func:`lenssim.lenssystem.chief.solve_aims`, aimed at the stop's centre); NaN where no ray
    of the field reaches the stop."""
    points, directions = field_sources(lens, angles_deg)
    aim, _ = chief.solve_aims(
        lens.prescription,
        _wavelength(lens, wavelength_nm),
        lens.entrance_pupil_z_mm,
        points=points,
        directions=directions,
    )
    return aim[:, 1]


def chief_ray_offset_mm(lens: LensSystemCamera, angle_deg: float, wavelength_nm: float | None = None) -> float:
    """:func:`chief_ray_offsets_mm` of one field; raises ValueError when it has no chief ray."""
    b = float(chief_ray_offsets_mm(lens, [angle_deg], wavelength_nm)[0])
    if not math.isfinite(b):
        raise ValueError(f"the chief ray of the field {angle_deg:g}° does not reach the stop")
    return b


def _propagate(points, directions, z):
    """Points of the rays (after the last surface) on the plane ``z``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (z - points[:, 2]) / directions[:, 2]
    return points + t[:, None] * directions


def chief_ray_images_mm(
    lens: LensSystemCamera, angles_deg, wavelength_nm: float | None = None, apertures: bool = False
) -> np.ndarray:
    """(N, 2): (x, y) where the real chief ray of each field angle meets the sensor plane (mm);
    NaN where it is blocked (``apertures``: by a clear semi-diameter too; otherwise only by a
    missed surface or total reflection)."""
    angles = np.atleast_1d(np.asarray(angles_deg, np.float64))
    w = _wavelength(lens, wavelength_nm)
    b = chief_ray_offsets_mm(lens, angles, w)
    out = np.full((len(angles), 2), np.nan)
    rows = np.flatnonzero(np.isfinite(b))
    if not len(rows):
        return out
    p = lens.prescription if apertures else _opened(lens.prescription, len(lens.prescription.surfaces))
    points, directions, alive = trace_numpy(
        p, w, *object_rays(lens, angles[rows], np.zeros(len(rows)), b[rows]), stop_radius=math.inf
    )
    alive &= directions[:, 2] > 0
    out[rows[alive]] = _propagate(points[alive], directions[alive], lens.sensor_z_mm)[:, :2]
    return out


def chief_ray_image_mm(
    lens: LensSystemCamera, angle_deg: float, wavelength_nm: float | None = None, apertures: bool = False
) -> tuple[float, float] | None:
    """:func:`chief_ray_images_mm` of one field: (x, y), or None when blocked."""
    x, y = chief_ray_images_mm(lens, [angle_deg], wavelength_nm, apertures)[0]
    return None if not math.isfinite(x) else (float(x), float(y))


def max_field_deg(lens: LensSystemCamera, wavelength_nm: float | None = None, limit_deg: float = 89.0) -> float:
    """The largest field angle (degrees, to 0.01°) whose real chief ray passes every clear
    semi-diameter and reaches the sensor: the field the lens's own semi-diameters allow. Found as
    the first blocked field of a 1° scan from the axis, refined by a 0.01° scan below it."""

    def passes(angles):
        return np.isfinite(chief_ray_images_mm(lens, angles, wavelength_nm, apertures=True)[:, 0])

    coarse = np.linspace(0.0, limit_deg, int(math.ceil(limit_deg)) + 1)
    ok = passes(coarse)
    if ok.all():
        return float(limit_deg)
    first = int(np.argmin(ok))
    if first == 0:
        return 0.0
    fine = np.linspace(coarse[first - 1], coarse[first], 101)
    ok = passes(fine)
    return float(fine[int(np.argmin(ok)) - 1])


def full_field_deg(lens: LensSystemCamera, cap_deg: float | None = None) -> float:
    """The lens's own full field (degrees): the smallest :func:`max_field_deg` over its traced
    wavelengths (so that every colour still passes at the full field), at most ``cap_deg``
    (default :data:`FIELD_CAP_DEG`: a lens whose stop is its first surface, a singlet or a
    doublet, has semi-diameters that stop no chief ray before 89°)."""
    cap = FIELD_CAP_DEG if cap_deg is None else float(cap_deg)
    return min(cap, min(max_field_deg(lens, w, limit_deg=cap) for w in sorted(set(lens.wavelengths_nm))))


# ----------------------------------------------------------------------------- beams and spots
@dataclasses.dataclass(frozen=True)
class Beam:
    """The rays of one field and wavelength that pass the lens.

    pupil_mm: (N, 2) their (a, b) on the entrance-pupil plane; sensor_mm: (N, 2) their (x, y) on
    the sensor plane; chief_mm: the chief ray's (x, y) there (None if blocked); cell_mm2: the
    entrance-pupil area each ray stands for; weights: (N,) each ray's share of the flux (1 for an
    object at infinity, whose beam is uniform over the pupil plane; for an object point the solid
    angle its cell subtends there, |Δz|·dA/d³, as :mod:`lenssim.lenssystem.spot` weighs it);
    paths: with ``paths=True``, (N, surfaces + 2, 3) the points of each ray from its start
    through every surface to the sensor, else None.
    """

    angle_deg: float
    wavelength_nm: float
    pupil_mm: np.ndarray
    sensor_mm: np.ndarray
    chief_mm: tuple[float, float] | None
    cell_mm2: float
    weights: np.ndarray
    paths: np.ndarray | None = None

    @property
    def centroid_mm(self) -> tuple[float, float]:
        """The flux-weighted mean of the sensor hits (mm)."""
        x, y = np.average(self.sensor_mm, axis=0, weights=self.weights)
        return float(x), float(y)


def _trace_to_sensor(
    lens, wavelength_nm, origins, directions, want_paths=False
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    path: list | None = [] if want_paths else None
    points, out_dirs, alive = trace_numpy(
        lens.prescription,
        wavelength_nm,
        origins,
        directions,
        stop_radius=lens.stop_radius_mm,
        blades=lens.blades,
        rotation_rad=lens.rotation_rad,
        path=path,
    )
    alive &= out_dirs[:, 2] > 0
    hits = _propagate(points, out_dirs, lens.sensor_z_mm)
    paths = None
    if want_paths:
        assert path is not None  # the list trace_numpy filled
        paths = np.stack([origins] + [np.column_stack(p) for p in path] + [hits], axis=1)
    return hits, alive, paths


def _grid(lo_a, hi_a, lo_b, hi_b, grid, meridional):
    """Cell centres of a grid² lattice over [lo_a, hi_a] × [lo_b, hi_b] (a row at a = 0 when
    ``meridional``), and the cell size (step_a, step_b)."""
    step_a, step_b = (hi_a - lo_a) / grid, (hi_b - lo_b) / grid
    cb = lo_b + step_b * (np.arange(grid) + 0.5)
    if meridional:
        return np.zeros(grid), cb, (1.0, step_b)
    ca = lo_a + step_a * (np.arange(grid) + 0.5)
    ga, gb = np.meshgrid(ca, cb, indexing="xy")
    return ga.ravel(), gb.ravel(), (step_a, step_b)


def beam(
    lens: LensSystemCamera,
    angle_deg: float,
    wavelength_nm: float | None = None,
    grid: int = 64,
    meridional: bool = False,
    paths: bool = False,
) -> Beam:
    """The passing rays of field ``angle_deg``, ``wavelength_nm`` (None: the primary).

    A square of the entrance-pupil plane centred on the chief ray's crossing, 1.5 paraxial
    entrance-pupil radii wide (doubled, up to 4 times, while rays at its edge still pass), is
    traced on a coarse 64² lattice; then a ``grid``² lattice (``meridional``: one row of ``grid``
    rays at a = 0) over the box of the passing points, grown by one coarse cell, gives the beam.
    Its rays sample the entrance pupil uniformly (cell_mm2 each)."""
    w = _wavelength(lens, wavelength_nm)
    try:
        b0 = chief_ray_offset_mm(lens, angle_deg, w)
    except ValueError:  # no chief ray: centre the lattice on the paraxial one
        b0 = 0.0
    half, coarse = 1.5 * entrance_pupil_radius_mm(lens), 64
    for _ in range(5):
        a, b, (step, _) = _grid(-half, half, b0 - half, b0 + half, coarse, False)
        _, alive, _ = _trace_to_sensor(lens, w, *object_rays(lens, angle_deg, a, b))
        edge = (np.abs(a) > half - step) | (np.abs(b - b0) > half - step)
        if not np.any(alive & edge):
            break
        half *= 2.0
    if np.any(alive):
        box = (a[alive].min() - step, a[alive].max() + step, b[alive].min() - step, b[alive].max() + step)
        if meridional:  # the beam's meridional section: its b extent at a = 0
            box = (
                (0.0, 0.0, b[alive & (np.abs(a) < step)].min() - step, b[alive & (np.abs(a) < step)].max() + step)
                if np.any(alive & (np.abs(a) < step))
                else box
            )
        a, b, cell = _grid(*box, grid, meridional)
    else:
        a, b, cell = _grid(-half, half, b0 - half, b0 + half, grid, meridional)
    origins, directions = object_rays(lens, angle_deg, a, b)
    hits, alive, ray_paths = _trace_to_sensor(lens, w, origins, directions, paths)
    weights = np.ones(int(alive.sum()))
    if _finite_focus(lens):
        delta = np.column_stack([a, b, np.full(len(a), lens.entrance_pupil_z_mm)])[alive] - origins[alive]
        weights = np.abs(delta[:, 2]) / np.linalg.norm(delta, axis=1) ** 3
    chief_hit = chief_ray_image_mm(lens, angle_deg, w)
    return Beam(
        float(angle_deg),
        w,
        np.column_stack([a, b])[alive],
        hits[alive][:, :2],
        chief_hit,
        cell[0] * cell[1],
        weights,
        None if ray_paths is None else ray_paths[alive],
    )


# ----------------------------------------------------------------------------- curves
def paraxial_image_scale_mm(lens: LensSystemCamera, wavelength_nm: float | None = None) -> float:
    """S (mm): the paraxial image height at the sensor plane is S·tan θ."""
    w = _wavelength(lens, wavelength_nm)
    p = lens.prescription
    return paraxial.chief_ray_scale_mm(p, p.indices(w), lens.sensor_z_mm)


def distortion_percent(lens: LensSystemCamera, angles_deg, wavelength_nm: float | None = None) -> np.ndarray:
    """100·(h_real − h_paraxial)/h_paraxial at each field angle: h_real the real chief ray's
    height on the sensor, h_paraxial = S·tan θ (:func:`paraxial_image_scale_mm`); 0 at θ = 0
    (the limit), NaN where the chief ray is blocked. < 0: barrel, > 0: pincushion."""
    angles = np.atleast_1d(np.asarray(angles_deg, np.float64))
    ideal = paraxial_image_scale_mm(lens, wavelength_nm) * np.tan(np.radians(angles))
    heights = chief_ray_images_mm(lens, angles, wavelength_nm)[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = 100.0 * (heights - ideal) / ideal
    return np.where(angles == 0, 0.0, out)


def relative_illumination(
    lens: LensSystemCamera, angles_deg, wavelength_nm: float | None = None, grid: int = 256
) -> np.ndarray:
    """E(θ)/E(0): the exit pupil's projected solid angle from the sensor point where the chief
    ray of field θ lands, over its axial value, both from
    :func:`lenssim.lenssystem.pupil.irradiance_factor` (the factor the film records; a round
    stop); NaN where the chief ray is blocked."""
    w = _wavelength(lens, wavelength_nm)
    p = lens.prescription
    angles = np.atleast_1d(np.asarray(angles_deg, np.float64))
    radii = np.hypot(*chief_ray_images_mm(lens, angles, w).T)
    radii[angles == 0] = 0.0
    axial = pupil.irradiance_factor(p, lens.sensor_z_mm, 0.0, w, lens.stop_radius_mm, grid)
    out = np.full(len(angles), np.nan)
    for i, r in enumerate(radii):
        if math.isfinite(r) and axial > 0:
            out[i] = (
                1.0
                if r == 0
                else pupil.irradiance_factor(p, lens.sensor_z_mm, float(r), w, lens.stop_radius_mm, grid) / axial
            )
    return out


def longitudinal_colour_mm(lens: LensSystemCamera, wavelengths_nm) -> np.ndarray:
    """The paraxial focus shift z′(λ) − z′(λ_primary) (mm, + away from the lens) of the
    in-focus object plane's image at each wavelength: for an object at infinity the change
    of the back focal length."""
    p = lens.prescription
    distance = math.inf
    if _finite_focus(lens):
        distance = lens.focus_distance_mm - lens.entrance_pupil_z_mm  # from the first vertex

    def image_z(w):
        return paraxial.conjugate(p, p.indices(float(w)), distance).image_z_mm

    ref = image_z(lens.primary_nm)
    return np.array([image_z(w) - ref for w in np.atleast_1d(np.asarray(wavelengths_nm, np.float64))])


def geometric_mtf(coordinates_mm, frequencies_per_mm, weights=None) -> np.ndarray:
    """|Σ wᵢ·exp(−2πi·ν·xᵢ)| / Σ wᵢ at each spatial frequency ν (cycles/mm): the modulus of the
    Fourier transform of the line-spread function made of the ray intercepts xᵢ (mm, projected
    on one direction), the geometric MTF (no diffraction). 1 at ν = 0; unchanged by a shift."""
    x = np.asarray(coordinates_mm, np.float64).ravel()
    nu = np.atleast_1d(np.asarray(frequencies_per_mm, np.float64))
    w = np.ones_like(x) if weights is None else np.asarray(weights, np.float64).ravel()
    if len(x) == 0 or w.sum() <= 0:
        return np.full(len(nu), math.nan)
    x = x - np.average(x, weights=w)
    out = np.empty(len(nu))
    for i in range(0, len(nu), 64):  # bounded memory for many rays
        phase = 2.0 * math.pi * np.outer(nu[i : i + 64], x)
        out[i : i + 64] = np.hypot(np.cos(phase) @ w, np.sin(phase) @ w)
    return out / w.sum()


def mtf_curves(
    lens: LensSystemCamera, angle_deg: float, frequencies_per_mm, wavelength_nm: float | None = None, grid: int = 128
) -> tuple[np.ndarray, np.ndarray]:
    """(tangential, sagittal) geometric MTF (:func:`geometric_mtf`) of the spot of field
    ``angle_deg`` on the sensor: its intercepts projected on y, and on x, weighted by flux."""
    b = beam(lens, angle_deg, wavelength_nm, grid)
    return (
        geometric_mtf(b.sensor_mm[:, 1], frequencies_per_mm, b.weights),
        geometric_mtf(b.sensor_mm[:, 0], frequencies_per_mm, b.weights),
    )


# ----------------------------------------------------------------------------- element outlines
def surface_profile(prescription: Prescription, index: int, samples: int = 41) -> np.ndarray:
    """(samples, 2) (z, y) points of surface ``index`` over ± its semi-diameter (mm)."""
    surf = trace_surfaces(prescription)[index]
    y = np.linspace(-surf.semi_diameter_mm, surf.semi_diameter_mm, samples)
    return np.column_stack([surf.z_mm + sag(NP, y * y, surf), y])


def element_outlines(prescription: Prescription, samples: int = 41) -> list[np.ndarray]:
    """The lens elements' outlines in the meridional plane: for each glass (a medium other than
    air between two surfaces) a closed (M, 2) polygon of (z, y) points, mm: the front surface's
    sag over ± its semi-diameter, the rear surface's back, joined by flat rims at the larger of
    the two semi-diameters."""
    out = []
    for i in range(len(prescription.surfaces) - 1):
        if prescription.surfaces[i].medium.kind == "air":
            continue
        f, r = surface_profile(prescription, i, samples), surface_profile(prescription, i + 1, samples)
        rim = max(f[-1, 1], r[-1, 1])
        points = [[f[0, 0], -rim], *f, [f[-1, 0], rim], [r[-1, 0], rim], *r[::-1], [r[0, 0], -rim]]
        out.append(np.array(points))
    return out


__all__ = [
    "Beam",
    "CHANNEL_WAVELENGTHS_NM",
    "COLOUR_RANGE_NM",
    "FIELD_CAP_DEG",
    "FIELD_FRACTIONS",
    "FIELD_FROM",
    "beam",
    "chief_ray_image_mm",
    "chief_ray_images_mm",
    "chief_ray_offset_mm",
    "chief_ray_offsets_mm",
    "distortion_percent",
    "element_outlines",
    "entrance_pupil_radius_mm",
    "field_sources",
    "full_field_deg",
    "geometric_mtf",
    "longitudinal_colour_mm",
    "max_field_deg",
    "mtf_curves",
    "object_rays",
    "paraxial_image_scale_mm",
    "relative_illumination",
    "setup",
    "surface_profile",
]
