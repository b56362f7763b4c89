"""The truth's ``lens.system`` entry of a frame rendered through a lens system.

Keys: ``prescription`` (as read: surfaces, media with their dispersion coefficients, source and
citation), ``state`` (how the camera set it up: sensor position, stop radius, f-number, focus,
entrance pupil — the camera centre — and the working f-number the sensor's camera equation
uses, measured with real rays), ``wavelengths_nm`` (R, G, B) and ``paraxial``: one table per
traced wavelength (:func:`lenssim.lenssystem.paraxial.paraxial_summary`, at the set stop and
the focused sensor position), keyed by channel name; with the camera's K, image size and pixel
pitch also ``opencv_fit``: the best OpenCV distortion fit per channel, with its RMS and maximum
residual in pixels (:func:`lenssim.lenssystem.fit.opencv_fit`). Lengths in mm, positions z in
the lens frame (:mod:`lenssim.lenssystem`).

:class:`~lenssim.lenssystem.camera.LensState` rebuilds from such an entry what chief rays and spots need
(:func:`setup_from_truth`), for ``lenssim.project``.
"""

from __future__ import annotations

import math

from lenssim.lenssystem import pupil
from lenssim.lenssystem.camera import LensState
from lenssim.lenssystem.fit import opencv_fit
from lenssim.lenssystem.paraxial import object_distance_for_image, paraxial_summary
from lenssim.lenssystem.prescription import Prescription


def _finite(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _field_deg(lens, half_diagonal_mm) -> float:
    """The object-space field angle (deg) of the sensor's corner for a lens focused at infinity."""
    return math.degrees(math.atan(half_diagonal_mm / lens.efl_mm))


def state_truth(lens) -> dict:
    """How the camera set the lens up (:class:`lenssim.lenssystem.camera.LensSystemCamera`)."""
    return {
        "sensor_z_mm": lens.sensor_z_mm,
        "back_focal_distance_mm": lens.sensor_z_mm - lens.prescription.vertex_z_mm()[-1],
        "stop_radius_mm": lens.stop_radius_mm,
        "f_number": lens.f_number,
        "focus_distance_mm": _finite(lens.focus_distance_mm),
        "entrance_pupil_z_mm": lens.entrance_pupil_z_mm,
        "efl_mm": lens.efl_mm,
        "working_f_number_real": lens.working_f_number,
        "aperture_blades": lens.blades,
        "aperture_rotation_rad": lens.rotation_rad,
        "definition": "camera centre = entrance pupil centre (G wavelength); camera z = (entrance_pupil_z_mm − z)"
        "·1e-3 m; the film records radiance × relative illumination; working_f_number_real = "
        "√(π / (4·G₀)), G₀ the on-axis exit pupil's projected solid angle from real rays",
    }


def paraxial_tables(lens, wavelengths_nm, names, half_diagonal_mm: float | None = None) -> dict:
    """``{name: paraxial_summary}`` at each of ``wavelengths_nm``, for the lens as the camera set it
    up (its stop radius; the focused sensor, or the object at infinity). The Seidel sums' field
    is the chief ray to the image height ``half_diagonal_mm`` (default: the sensor's corner).
    A wavelength whose rear focal point lies behind the focused sensor (the sensor is conjugate
    to no real object there: a dispersive lens focused beyond some 100 m) gets the table of the
    object at the focus distance instead, its field at that image's plane."""

    at_infinity = math.isinf(lens.focus_distance_mm)
    half_diagonal = lens.film_radius_mm / pupil.FILM_MARGIN if half_diagonal_mm is None else half_diagonal_mm
    out = {}
    for name, w in zip(names, wavelengths_nm, strict=True):
        conjugate = {"sensor_z_mm": None if at_infinity else lens.sensor_z_mm}
        if (
            not at_infinity
            and not object_distance_for_image(lens.prescription, lens.prescription.indices(w), lens.sensor_z_mm) > 0
        ):
            # the sensor lies before this wavelength's rear focal point (longitudinal colour of a lens
            # focused far away, or rounding): no real object is sharp there, so the table is that of
            # the object the camera is focused on (its distance in front of the first vertex)
            conjugate = {"object_distance_mm": lens.focus_distance_mm - lens.entrance_pupil_z_mm}
        out[name] = paraxial_summary(
            lens.prescription,
            w,
            stop_semi_diameter_mm=lens.stop_radius_mm,
            **conjugate,
            image_height_mm=half_diagonal if not at_infinity else None,
            field_angle_deg=None if not at_infinity else _field_deg(lens, half_diagonal),
        )
    return out


def system_truth(
    lens,
    channel_names=("R", "G", "B"),
    wavelengths_nm=None,
    half_diagonal_mm: float | None = None,
    K=None,
    image_size=None,
    pitch_m=None,
) -> dict:
    """The whole ``lens.system`` entry: one paraxial table per channel name at the traced
    wavelengths, or at ``wavelengths_nm`` with the Seidel field at ``half_diagonal_mm`` (as
    ``lenssim lens info`` gives them; :func:`paraxial_tables`). With the camera's ``K`` (3×3),
    ``image_size`` (W, H) and ``pitch_m`` (x, y) also ``opencv_fit`` at the traced wavelengths."""
    wavelengths = tuple(lens.wavelengths_nm if wavelengths_nm is None else wavelengths_nm)
    out = {
        "prescription": lens.prescription.truth(),
        "wavelengths_nm": list(wavelengths),
        "state": state_truth(lens),
        "paraxial": paraxial_tables(lens, wavelengths, channel_names, half_diagonal_mm),
    }
    if K is not None and image_size is not None and pitch_m is not None:
        out["opencv_fit"] = cached_opencv_fit(lens, K, image_size, pitch_m, tuple(channel_names))
    return out


_FIT_CACHE: dict = {}


def cached_opencv_fit(lens, K, image_size, pitch_m, channel_names=("R", "G", "B")) -> dict:
    """:func:`lenssim.lenssystem.fit.opencv_fit`, kept for the last 8 set-ups (a batch or a
    calibration dataset renders many frames of one focused lens; the camera caches that lens
    object, so its identity is the key, held with it)."""
    import copy

    import numpy as np

    key = (
        id(lens),
        np.asarray(K, np.float64).tobytes(),
        tuple(int(v) for v in image_size),
        tuple(float(p) for p in pitch_m),
        tuple(channel_names),
    )
    hit = _FIT_CACHE.get(key)
    if hit is None or hit[0] is not lens:
        hit = (lens, opencv_fit(lens, K, image_size, pitch_m, channel_names))
        while len(_FIT_CACHE) >= 8:
            _FIT_CACHE.pop(next(iter(_FIT_CACHE)))
        _FIT_CACHE[key] = hit
    return copy.deepcopy(hit[1])


def setup_from_truth(system: dict) -> LensState:
    """The :class:`~lenssim.lenssystem.camera.LensState` of a truth's ``lens.system`` entry (as
    :func:`system_truth` wrote it,
    or read back from the JSON, where inf is "inf" or null)."""
    st = system["state"]
    focus = st.get("focus_distance_mm")
    return LensState(
        Prescription.from_truth(system["prescription"]),
        tuple(float(w) for w in system["wavelengths_nm"]),
        float(st["sensor_z_mm"]),
        float(st["stop_radius_mm"]),
        float(st["entrance_pupil_z_mm"]),
        float(st["efl_mm"]),
        float(st["f_number"]),
        math.inf if focus is None else float(focus),
        int(st.get("aperture_blades") or 0),
        float(st.get("aperture_rotation_rad") or 0.0),
    )
