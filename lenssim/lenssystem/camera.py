"""A lens system set up as a camera: stopped down, focused, with its K and its pupil bounds.

This is where the lens frame (mm, z towards the sensor, first vertex at 0) meets lenssim's
camera frame (OpenCV, metres, z towards the scene):

- the camera centre (the origin of the camera frame, the point ``camera.position`` names) is
  the centre of the entrance pupil at the primary wavelength: every chief ray in object space
  passes through it, so K maps directions from it to pixels, as for the pinhole;
- camera coordinates: X_c = x·1e-3, Y_c = y·1e-3, Z_c = (z_EP − z)·1e-3 (a reflection of the lens
  frame; the lens is rotationally symmetric, and the stop's polygon angle is measured from +x
  towards +y in both);
- the image is inverted: pixel (u, v) lies on the sensor at x = −(u − cx)·pitch_x,
  y = −(v − cy)·pitch_y;
- ``focus_distance_m`` is the camera-frame depth of the in-focus plane (from the entrance pupil,
  like the thin lens's, whose pupil is the lens).

At the primary wavelength (the G channel's): focus moves the sensor to where a real ray from
the on-axis object point at 10⁻³ of the pupil meets the axis (the paraxial image, found with
the real trace), so focus breathing follows; the EFL, the entrance pupil, the stop radius for
an f-number N = EFL / D_EP and K's focal lengths at that sensor are the paraxial ones
(:mod:`lenssim.lenssystem.paraxial`, one implementation for the camera and the truth).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from lenssim.base.errors import ConfigError, UserError
from lenssim.camera.intrinsics import intrinsics_matrix
from lenssim.camera.model import Camera
from lenssim.lenssystem import paraxial, pupil
from lenssim.lenssystem.prescription import Prescription
from lenssim.lenssystem.trace import trace_numpy

#: Relative heights of the near-axis real rays.
_SMALL = 1e-3
_SMALL_ANGLE = 1e-4
#: Focus distances tried for the range a refused focus names (:func:`focusable_range_mm`).
FOCUS_SAMPLES = 64


@dataclasses.dataclass(frozen=True)
class LensState:
    """A prescription as one camera set it up (mm, nm; lens frame): what the chief rays, spots
    and the truth need; :class:`LensSystemCamera` adds what the renderer needs, and
    :func:`lenssim.lenssystem.truth.setup_from_truth` rebuilds a LensState from a truth.

    wavelengths_nm: the traced R, G, B wavelengths (RGB variants draw one per ray); the G one is
        the primary (focus, K, pupil position).
    sensor_z_mm: the focused sensor plane. stop_radius_mm: the stop's radius at ``f_number``.
    entrance_pupil_z_mm: z of the entrance pupil (the camera centre). efl_mm: effective focal
        length at the primary wavelength. focus_distance_mm: object depth in focus (inf allowed).
    blades, rotation_rad: the stop's shape (0 = round).
    """

    prescription: Prescription
    wavelengths_nm: tuple[float, ...]
    sensor_z_mm: float
    stop_radius_mm: float
    entrance_pupil_z_mm: float
    efl_mm: float
    f_number: float
    focus_distance_mm: float
    blades: int = 0
    rotation_rad: float = 0.0

    @property
    def primary_nm(self) -> float:
        return self.wavelengths_nm[1] if len(self.wavelengths_nm) > 1 else self.wavelengths_nm[0]

    def lens_from_camera_mm(self, points_m) -> np.ndarray:
        """(N, 3) camera-frame points (m) → lens-frame points (mm)."""
        p = np.asarray(points_m, np.float64).reshape(-1, 3) * 1e3
        return np.column_stack([p[:, 0], p[:, 1], self.entrance_pupil_z_mm - p[:, 2]])

    def camera_from_lens_m(self, points_mm) -> np.ndarray:
        p = np.asarray(points_mm, np.float64).reshape(-1, 3)
        return np.column_stack([p[:, 0], p[:, 1], self.entrance_pupil_z_mm - p[:, 2]]) * 1e-3


@dataclasses.dataclass(frozen=True, kw_only=True)
class LensSystemCamera(LensState):
    """A :class:`LensState` with the sampling data of the ray kernel.

    pupil_bounds_mm: (BINS, 4) exit-pupil boxes (:func:`lenssim.lenssystem.pupil.exit_pupil_bounds`),
        film_radius_mm the sensor radius they cover. axial_factor_sr: G₀ (pupil module).
    """

    pupil_bounds_mm: np.ndarray
    film_radius_mm: float
    axial_factor_sr: float

    @property
    def working_f_number(self) -> float:
        return pupil.working_f_number(self.axial_factor_sr)


# ----------------------------------------------------------------------------- near-axis rays
def _trace_one(prescription, wavelength_nm, origin, direction, backward=False, stop_radius=None):
    points, directions, alive = trace_numpy(prescription, wavelength_nm, [origin], [direction], backward, stop_radius)
    return points[0], directions[0], bool(alive[0])


def check_near_axis_ray(prescription: Prescription, wavelength_nm: float) -> None:
    """Raise ValueError when a real ray parallel to the axis, 10⁻³ of the front semi-diameter
    from it, does not pass the lens (no ray would reach the sensor), or leaves it parallel (an
    afocal lens: no image)."""
    h = _SMALL * prescription.surfaces[0].semi_diameter_mm
    _, d, ok = _trace_one(prescription, wavelength_nm, (h, 0.0, -1.0), (0.0, 0.0, 1.0), stop_radius=math.inf)
    if not ok:
        raise ValueError(
            "no ray reaches the sensor: a ray parallel to the axis, 10⁻³ of the front "
            "semi-diameter from it, is blocked (a semi-diameter, the stop, or total reflection)"
        )
    if d[0] == 0:
        raise ValueError(
            "the lens is afocal: a ray parallel to the axis leaves it parallel (no power, no image; "
            "a camera lens must focus)"
        )


def efl_mm(prescription: Prescription, wavelength_nm: float) -> float:
    """Effective focal length (mm) at ``wavelength_nm`` (:func:`lenssim.lenssystem.paraxial.cardinal_points`)."""
    return float(paraxial.cardinal_points(prescription, prescription.indices(wavelength_nm)).efl_mm)


def entrance_pupil_z_mm(prescription: Prescription, wavelength_nm: float) -> float:
    """z of the entrance pupil (mm, lens frame; :func:`lenssim.lenssystem.paraxial.pupils`)."""
    return float(paraxial.pupils(prescription, prescription.indices(wavelength_nm))[0].position_z_mm)


def image_z_mm(
    prescription: Prescription, wavelength_nm: float, object_z_mm: float, ep_z: float, ep_radius: float
) -> float | None:
    """z where a real ray from the on-axis object point at ``object_z_mm`` (−inf: at infinity),
    aimed at 10⁻³ of the entrance pupil, meets the axis behind the lens; None when it does not
    (a virtual image: the object is inside the front focal length) or the ray is blocked."""
    h = _SMALL * ep_radius
    start_z = min(0.0, ep_z) - 1.0
    if math.isinf(object_z_mm):
        origin, direction = (h, 0.0, start_z), (0.0, 0.0, 1.0)
    else:
        # started on its way, at z = start_z (or at the object point, when that is nearer): a
        # distant object's ray then keeps its precision (from z = −1e15 mm the hit on the first
        # surface would be uncertain by ~0.1 mm), and its direction is (slope, 0, 1)
        slope = h / (ep_z - object_z_mm)
        start_z = max(start_z, object_z_mm)
        origin, direction = (slope * (start_z - object_z_mm), 0.0, start_z), (slope, 0.0, 1.0)
    crossing = _axis_crossing_z_mm(prescription, wavelength_nm, origin, direction)
    return None if crossing is None or not crossing[1] else crossing[0]


def _axis_crossing_z_mm(prescription, wavelength_nm, origin, direction):
    """(z, ahead) where the near-axis ray (origin, direction) meets the axis after the lens: ahead
    is True when it meets it behind the last surface it left (a real image), False when only
    its line, extended backwards, does (a virtual image, or one inside the lens); None when the
    ray is blocked or leaves parallel to the axis (an image at infinity)."""
    p, d, ok = _trace_one(prescription, wavelength_nm, origin, direction, stop_radius=math.inf)
    if not ok or d[2] <= 0 or d[0] == 0 or not math.isfinite(p[0] / d[0]):
        return None
    return float(p[2] - p[0] * d[2] / d[0]), bool(p[0] * d[0] < 0)


def focal_lengths_px(prescription, wavelength_nm, ep_z, sensor_z, pitch_m) -> tuple[float, float]:
    """(fx, fy) of K: a chief ray through the entrance pupil's centre from an object point at
    camera direction X/Z = −10⁻⁴ (it travels towards +x in the lens frame) meets the sensor
    plane at x = y; the image is inverted (pixel u − cx = −x/pitch), so u − cx = fx·X/Z gives
    f = y / 10⁻⁴, over the pitch. The real ray at this angle is the paraxial chief ray
    (:func:`lenssim.lenssystem.paraxial.chief_ray_scale_mm`) to ~1e-8 relative."""
    start_z = min(0.0, ep_z) - 1.0
    t = _SMALL_ANGLE
    origin = (t * (start_z - ep_z), 0.0, start_z)
    p, d, ok = _trace_one(prescription, wavelength_nm, origin, (t, 0.0, 1.0), stop_radius=math.inf)
    if not ok:
        raise ValueError("the near-axis chief ray does not pass the lens")
    y = p[0] + d[0] * (sensor_z - p[2]) / d[2]
    f_mm = y / t
    return f_mm * 1e-3 / pitch_m[0], f_mm * 1e-3 / pitch_m[1]


def _distance_m(focus_mm: float) -> str:
    return "infinity" if math.isinf(focus_mm) else f"{focus_mm * 1e-3:.4g} m"


def focusable_range_mm(
    prescription: Prescription, wavelength_nm: float, ep_z: float, ep_radius: float, samples: int = FOCUS_SAMPLES
) -> tuple[float, float] | None:
    """(nearest, farthest) focus distance (mm from the entrance pupil; inf: infinity) whose image
    (:func:`image_z_mm`) lies behind the last surface, or None when none does: found among
    ``samples`` distances spaced logarithmically from the lens to 10⁸ EFL, and infinity, and
    each end refined by bisection to 0.1 % (for the message of a distance that cannot be
    focused; a lens with several separate ranges gives the outermost ends). Nearest is
    ``max(ep_z, 0)``, the front vertex's distance, when the lens focuses from its front on."""
    last_z = prescription.vertex_z_mm()[-1]
    efl = abs(efl_mm(prescription, wavelength_nm))
    front = max(ep_z, 0.0)
    near = front + 1e-3 * efl

    def focuses(d):
        z = image_z_mm(prescription, wavelength_nm, -math.inf if math.isinf(d) else ep_z - d, ep_z, ep_radius)
        return z is not None and z > last_z

    distances = [*(float(d) for d in np.geomspace(near, near + 1e8 * efl, samples)), math.inf]
    ok = [focuses(d) for d in distances]
    if not any(ok):
        return None
    first, last = ok.index(True), len(ok) - 1 - ok[::-1].index(True)

    def refine(good, bad):  # bisect (geometrically) between a focusable and an unfocusable distance
        for _ in range(40):
            if abs(bad - good) <= 1e-3 * min(good, bad):
                break
            mid = math.sqrt(good * bad)
            good, bad = (mid, bad) if focuses(mid) else (good, mid)
        return good

    lo = front if first == 0 else refine(distances[first], distances[first - 1])
    hi = distances[last] if last == len(ok) - 1 else refine(distances[last], distances[last + 1])
    return lo, hi


def unfocusable(
    prescription: Prescription,
    wavelength_nm: float,
    focus_mm: float,
    ep_z: float,
    ep_radius: float,
    lens_where: str,
    default: bool = False,
) -> str:
    """The message for a focus distance ``focus_mm`` (mm from the entrance pupil; inf; ``default``:
    infinity because none was given) whose image does not lie behind the last surface: where the
    image falls and which distances the lens can focus (:func:`focusable_range_mm`)."""
    last_z = prescription.vertex_z_mm()[-1]
    last = prescription.surfaces[-1].where or "the last surface"
    h = _SMALL * ep_radius
    if math.isinf(focus_mm):
        origin, direction = (h, 0.0, min(0.0, ep_z) - 1.0), (0.0, 0.0, 1.0)
    else:
        object_z = ep_z - focus_mm
        start_z = max(min(0.0, ep_z) - 1.0, object_z)
        slope = h / focus_mm
        origin, direction = (slope * (start_z - object_z), 0.0, start_z), (slope, 0.0, 1.0)
    crossing = _axis_crossing_z_mm(prescription, wavelength_nm, origin, direction)
    if crossing is None:
        where = "its image lies at infinity, or the near-axis ray from it is blocked"
    elif crossing[1]:  # ahead, but not behind the last vertex: the image lies within the last surface's sag
        where = (
            f"its image would lie at z = {crossing[0]:.6g} mm, not behind the last surface ({last}, vertex "
            f"at z = {last_z:.6g} mm)"
        )
    elif crossing[0] > last_z or crossing[0] < 0.0:
        where = (
            f"its image is virtual (the rays leave the lens diverging, as from z = {crossing[0]:.6g} mm; "
            "the front vertex is at z = 0)"
        )
    else:
        where = (
            f"its image would lie inside the lens, at z = {crossing[0]:.6g} mm, "
            f"{last_z - crossing[0]:.4g} mm before the last surface ({last}, vertex at z = {last_z:.6g} mm), "
            "where no sensor can be"
        )
    span = focusable_range_mm(prescription, wavelength_nm, ep_z, ep_radius)
    if span is None:
        allowed = "this lens focuses no distance from the lens to infinity behind its last surface"
    elif span[0] == span[1]:
        allowed = f"allowed: about {_distance_m(span[0])}"
    elif span[0] <= max(ep_z, 0.0):
        allowed = f"allowed: from the front vertex to about {_distance_m(span[1])}"
    else:
        allowed = f"allowed: about {_distance_m(span[0])} to {_distance_m(span[1])}"
    what = _distance_m(focus_mm) + (" (the default)" if default else "")
    return f"{what} cannot be focused by {lens_where}: {where} ({allowed})"


# ----------------------------------------------------------------------------- the camera
def focus_lens(
    prescription: Prescription,
    wavelengths_nm,
    f_number: float | None,
    focus_distance_m: float | None,
    width: int,
    height: int,
    pitch_m,
    principal_point,
    blades: int = 0,
    rotation_rad: float = 0.0,
    source: str = "",
) -> LensSystemCamera:
    """Stop down, focus and bound the pupil of ``prescription`` for a camera; raises ConfigError
    (``camera.f_number``, ``camera.focus_distance_m``, ``camera.lens_file``) for what cannot be:
    the paraxial optics' own refusals (an afocal lens, a stop at a focal point; UserError naming
    the lens file) become ``camera.lens_file``'s."""
    try:
        return _focus_lens(
            prescription,
            wavelengths_nm,
            f_number,
            focus_distance_m,
            width,
            height,
            pitch_m,
            principal_point,
            blades,
            rotation_rad,
            source,
        )
    except ConfigError:
        raise
    except UserError as err:
        raise ConfigError(source, "camera.lens_file", str(err)) from None


def _focus_lens(
    prescription,
    wavelengths_nm,
    f_number,
    focus_distance_m,
    width,
    height,
    pitch_m,
    principal_point,
    blades,
    rotation_rad,
    source,
) -> LensSystemCamera:
    wavelengths_nm = tuple(float(w) for w in wavelengths_nm)
    primary = wavelengths_nm[1]
    lens_where = prescription.source or prescription.name
    indices = prescription.indices(primary)
    try:
        check_near_axis_ray(prescription, primary)
        efl = efl_mm(prescription, primary)
        ep_z = entrance_pupil_z_mm(prescription, primary)
        widest = paraxial.f_number(prescription, indices)
    except ValueError as err:
        raise ConfigError(source, "camera.lens_file", f"{lens_where}: {err}") from None
    if not (math.isfinite(efl) and math.isfinite(ep_z) and math.isfinite(widest) and widest > 0):
        raise ConfigError(
            source,
            "camera.lens_file",
            f"{lens_where}: the lens forms no image (EFL {efl:.4g} mm, "
            f"entrance pupil at z = {ep_z:.4g} mm, f/{widest:.4g}: an "
            "afocal or degenerate lens)",
        )
    if efl <= 0:
        raise ConfigError(
            source,
            "camera.lens_file",
            f"{lens_where}: the lens diverges (EFL {efl:.4g} mm): no real image reaches the sensor",
        )
    if f_number is None:
        f_number = widest
    elif f_number < widest * (1 - 1e-9):
        raise ConfigError(
            source,
            "camera.f_number",
            f"f/{f_number:.5g} is wider than the lens opens: its stop allows f/{widest:.5g} at the widest",
        )
    stop_r = paraxial.stop_semi_diameter_for_f_number(prescription, indices, f_number, source=source)
    ep_radius = efl / (2.0 * f_number)
    focus_mm = math.inf if focus_distance_m is None or math.isinf(focus_distance_m) else focus_distance_m * 1e3
    object_z = -math.inf if math.isinf(focus_mm) else ep_z - focus_mm
    if not math.isinf(object_z) and object_z >= -1e-9:
        raise ConfigError(
            source,
            "camera.focus_distance_m",
            f"{focus_distance_m:g} m lies inside the lens (its "
            f"front vertex is {ep_z * 1e-3:.4g} m "
            f"in front of the camera centre)",
        )
    sensor_z = image_z_mm(prescription, primary, object_z, ep_z, ep_radius)
    last_z = prescription.vertex_z_mm()[-1]
    if sensor_z is None or sensor_z <= last_z:
        raise ConfigError(
            source,
            "camera.focus_distance_m",
            unfocusable(prescription, primary, focus_mm, ep_z, ep_radius, lens_where, default=focus_distance_m is None),
        )
    pitch = tuple(pitch_m)
    cx, cy = principal_point
    corners_u = np.array([-0.5, width - 0.5]) - cx
    corners_v = np.array([-0.5, height - 0.5]) - cy
    film_radius = (
        pupil.FILM_MARGIN
        * float(np.hypot(np.abs(corners_u).max() * pitch[0], np.abs(corners_v).max() * pitch[1]))
        * 1e3
    )
    bounds = pupil.exit_pupil_bounds(prescription, sensor_z, film_radius, wavelengths_nm, stop_r)
    if not np.any(bounds[:, 1] > bounds[:, 0]):
        raise ConfigError(
            source,
            "camera.lens_file",
            f"{lens_where}: no ray from the sensor passes the lens at f/{f_number:.4g} focused at "
            f"{_distance_m(focus_mm)} (sensor at z = {sensor_z:.6g} mm, {sensor_z - last_z:.4g} mm "
            f"behind the last surface, {prescription.surfaces[-1].where or 'the last surface'}; "
            "allowed: a nearer focus or a wider aperture)",
        )
    g0 = pupil.irradiance_factor(prescription, sensor_z, 0.0, primary, stop_r)
    if g0 <= 0:
        raise ConfigError(source, "camera.lens_file", f"{lens_where}: no ray reaches the sensor's centre")
    return LensSystemCamera(
        prescription=prescription,
        wavelengths_nm=wavelengths_nm,
        sensor_z_mm=sensor_z,
        stop_radius_mm=stop_r,
        entrance_pupil_z_mm=ep_z,
        efl_mm=efl,
        f_number=float(f_number),
        focus_distance_mm=focus_mm,
        blades=int(blades),
        rotation_rad=float(rotation_rad),
        pupil_bounds_mm=bounds,
        film_radius_mm=film_radius,
        axial_factor_sr=g0,
    )


def intrinsics(lens: LensSystemCamera, pitch_m, principal_point) -> np.ndarray:
    """K (3×3, OpenCV pixels) at the focused sensor position, primary wavelength."""

    fx, fy = focal_lengths_px(lens.prescription, lens.primary_nm, lens.entrance_pupil_z_mm, lens.sensor_z_mm, pitch_m)
    return intrinsics_matrix(fx, fy, principal_point[0], principal_point[1])


# ----------------------------------------------------------------------------- from a scene
#: Camera keys that the lens file decides for a lens system (the message says why).
_NOT_WITH_LENS = {
    "fx_px": "K follows from the lens and the pixel pitch",
    "fy_px": "K follows from the lens and the pixel pitch",
    "focal_length_mm": "the lens file gives the focal length",
    "aperture_diameter_mm": "give camera.f_number (the stop is set so that EFL / entrance pupil = N)",
    "reference_depth_m": "it belongs to weak_perspective",
    "magnification": "it belongs to orthographic",
    "view_width_m": "it belongs to orthographic",
}


@functools.lru_cache(maxsize=32)
def _focused(prescription, wavelengths, f_number, focus_m, width, height, pitch, pp, blades, rotation, source):
    return focus_lens(prescription, wavelengths, f_number, focus_m, width, height, pitch, pp, blades, rotation, source)


def scene_camera(
    source: str,
    c: dict,
    prescription: Prescription,
    width: int,
    height: int,
    pitch_m,
    principal_point,
    rotation,
    translation,
):
    """The :class:`lenssim.camera.Camera` of a validated ``[camera]`` table with model "lens"
    (SI units out; focusing and bounding cached per lens, f-number, focus and sensor)."""

    for key, why in _NOT_WITH_LENS.items():
        if c.get(key) is not None:
            raise ConfigError(source, f"camera.{key}", f"does not apply to model 'lens': {why}")
    if c.get("skew_px"):
        raise ConfigError(source, "camera.skew_px", "does not apply to model 'lens' (a lens has no skew)")
    if pitch_m is None:
        raise ConfigError(source, "camera.pixel_pitch_um", "is required for model 'lens' (or sensor_width_mm)")
    blades = int(c["aperture_blades"])
    if blades in (1, 2):
        raise ConfigError(source, "camera.aperture_blades", f"must be 0 (circular) or >= 3 (got {blades:d})")
    focus = c["focus_distance_m"]
    lens = _focused(
        prescription,
        tuple(float(w) for w in c["wavelengths_nm"]),
        c["f_number"],
        None if focus is None else float(focus),
        int(width),
        int(height),
        tuple(pitch_m),
        tuple(float(p) for p in principal_point),
        blades,
        math.radians(c["aperture_rotation_deg"]),
        source,
    )
    K = intrinsics(lens, pitch_m, principal_point)
    return Camera(
        "lens",
        width,
        height,
        K,
        rotation,
        translation,
        focal_length_m=lens.efl_mm * 1e-3,
        pixel_pitch_m=tuple(pitch_m),
        f_number=lens.f_number,
        aperture_diameter_m=lens.efl_mm / lens.f_number * 1e-3,
        focus_distance_m=math.inf if focus is None else float(focus),
        sensor_distance_m=float(K[0, 0]) * pitch_m[0],
        aperture_blades=blades,
        aperture_rotation_rad=lens.rotation_rad,
        lens_system=lens,
    )
