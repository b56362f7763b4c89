"""The truth's ``lens.system`` entry of a frame rendered through a lens system.

Keys: ``prescription`` (as read: surfaces, media with their dispersion coefficients, source and
citation), ``state`` (how the camera set it up: sensor position, stop radius, f-number, focus,
entrance pupil — the camera centre — and the working f-number the sensor's camera equation
uses, measured with real rays), ``wavelengths_nm`` (R, G, B) and ``paraxial``: one table per
traced wavelength (:func:`lenssim.lenssystem.paraxial.paraxial_summary`, at the set stop and
the focused sensor position), keyed by channel name. Lengths in mm, positions z in the lens
frame (:mod:`lenssim.lenssystem`).
"""

from __future__ import annotations

import math

from lenssim.lenssystem import pupil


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


def system_truth(lens, channel_names=("R", "G", "B")) -> dict:
    """The whole ``lens.system`` entry."""
    from lenssim.lenssystem.paraxial import paraxial_summary

    at_infinity = math.isinf(lens.focus_distance_mm)
    # the Seidel sums' field: the chief ray to the sensor's corner (its half-diagonal)
    half_diagonal = lens.film_radius_mm / pupil.FILM_MARGIN
    paraxial = {name: paraxial_summary(lens.prescription, w, stop_semi_diameter_mm=lens.stop_radius_mm,
                                       sensor_z_mm=None if at_infinity else lens.sensor_z_mm,
                                       image_height_mm=half_diagonal if not at_infinity else None,
                                       field_angle_deg=None if not at_infinity else _field_deg(lens, half_diagonal))
                for name, w in zip(channel_names, lens.wavelengths_nm)}
    return {"prescription": lens.prescription.truth(), "wavelengths_nm": list(lens.wavelengths_nm),
            "state": state_truth(lens), "paraxial": paraxial}
