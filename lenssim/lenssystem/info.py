"""``lenssim lens info``: a lens file's paraxial table, as the truth's ``lens.system`` holds it.

:func:`lens_info` sets the lens up as a render would (:func:`lenssim.lenssystem.analysis.setup`:
stopped down to the f-number, focused with real rays at the focus distance) and returns the
truth's ``lens.system`` entry for it (:func:`lenssim.lenssystem.truth.system_truth`: the
prescription, the set-up ``state``, one ``paraxial`` table per wavelength), plus ``field``: the
Seidel sums' field, by default the largest field angle the lens's semi-diameters pass, at most
45° (:func:`lenssim.lenssystem.analysis.full_field_deg`). :func:`format_info` prints it as text: the
surfaces, the set-up, then the paraxial rows with one column per wavelength.

Wavelengths: three (R, G, B, as ``camera.wavelengths_nm``; G focuses) give tables named R, G, B
as in the truth; one gives a single table named ``mono``, the lens focused at that wavelength.
"""

from __future__ import annotations

import math

from lenssim.lenssystem import analysis
from lenssim.lenssystem.prescription import Prescription
from lenssim.lenssystem.truth import system_truth

#: The paraxial rows of the text table: (label, path into a paraxial_summary table).
ROWS = [
    ("efl_mm", ("efl_mm",)),
    ("bfl_mm", ("bfl_mm",)),
    ("f_number", ("f_number",)),
    ("working_f_number", ("working_f_number",)),
    ("entrance_pupil.position_mm", ("entrance_pupil", "position_mm")),
    ("entrance_pupil.diameter_mm", ("entrance_pupil", "diameter_mm")),
    ("exit_pupil.position_mm", ("exit_pupil", "position_mm")),
    ("exit_pupil.diameter_mm", ("exit_pupil", "diameter_mm")),
    ("principal_planes.front_mm", ("principal_planes", "front_mm")),
    ("principal_planes.rear_mm", ("principal_planes", "rear_mm")),
    ("petzval_sum_per_mm", ("petzval_sum_per_mm",)),
    *[(f"seidel.S{i}", ("seidel", f"S{i}")) for i in range(1, 6)],
    ("seidel.field_angle_deg", ("seidel", "field_angle_deg")),
]


def channel_names(wavelengths_nm) -> tuple[str, ...]:
    """R, G, B for three wavelengths, ``mono`` for one."""
    return ("R", "G", "B") if len(wavelengths_nm) == 3 else ("mono",)


def lens_info(
    prescription: Prescription,
    *,
    wavelengths_nm=analysis.CHANNEL_WAVELENGTHS_NM,
    f_number: float | None = None,
    focus_m: float | None = None,
    field_deg: float | None = None,
) -> dict:
    """The truth's ``lens.system`` entry of ``prescription`` set up at ``f_number`` (None: wide
    open) and ``focus_m`` (m from the entrance pupil; None: infinity), with one paraxial table
    per wavelength (three: R, G, B; one: mono), the Seidel sums at ``field_deg`` (degrees; None:
    the lens's largest), plus ``field`` {angle_deg, image_height_mm, from}."""
    wavelengths = tuple(float(w) for w in wavelengths_nm)
    traced = wavelengths if len(wavelengths) == 3 else wavelengths * 3
    lens = analysis.setup(prescription, f_number=f_number, focus_m=focus_m, wavelengths_nm=traced)
    given = field_deg is not None
    angle = float(field_deg) if field_deg is not None else analysis.full_field_deg(lens)
    height = analysis.paraxial_image_scale_mm(lens) * math.tan(math.radians(angle))
    out = system_truth(lens, channel_names(wavelengths), wavelengths, half_diagonal_mm=height)
    out["field"] = {
        "angle_deg": angle,
        "image_height_mm": height,
        "from": "--field-deg" if given else analysis.FIELD_FROM,
    }
    return out


def _cell(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, str):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    return f"{value:.6g}"


def _dig(table: dict, path):
    for key in path:
        table = table[key]
    return table


def format_info(info: dict) -> str:
    """The text report of :func:`lens_info`."""
    p, state = info["prescription"], info["state"]
    surfaces = p["surfaces"]
    stop = next(i for i, s in enumerate(surfaces) if s["is_stop"])
    lines = [
        f"lens: {p['name']}"
        + (f" ({p['source']})" if p["source"] and p["source"] != p["name"] else "")
        + f" — {len(surfaces)} surfaces, stop at surface {stop}"
    ]
    if p["citation"]:
        lines.append(f"source: {p['citation']}")
    focus = state["focus_distance_mm"]
    lines.append(
        f"set up: f/{state['f_number']:.4g} (stop radius {state['stop_radius_mm']:.4g} mm), focus "
        + ("infinity" if focus is None else f"{focus * 1e-3:g} m from the entrance pupil")
        + f", sensor at z = {state['sensor_z_mm']:.6g} mm ({state['back_focal_distance_mm']:.6g} mm "
        f"behind the last vertex), working f/{state['working_f_number_real']:.4g} (real rays)"
    )
    lines.append(
        f"Seidel field: {info['field']['angle_deg']:.4g}° (image height "
        f"{info['field']['image_height_mm']:.4g} mm; {info['field']['from']})"
    )
    lines.append("")
    head = f"{'#':>3} {'radius_mm':>12} {'thickness_mm':>12} {'semi_diam_mm':>12} {'conic':>8}  medium"
    lines.append(head)
    for i, s in enumerate(surfaces):
        medium = s["medium"]["name"] + (" (stop)" if s["is_stop"] else "")
        asph = "  aspheric " + ", ".join(f"{a:.4g}" for a in s["aspheric"]) if any(s["aspheric"]) else ""
        lines.append(
            f"{i:>3} {s['radius_mm']:>12.6g} {s['thickness_mm']:>12.6g} {s['semi_diameter_mm']:>12.6g} "
            f"{s['conic']:>8.4g}  {medium}{asph}"
        )
    lines.append("")
    names = list(info["paraxial"])
    width = 14
    lines.append(
        f"{'paraxial (mm; z in the lens frame)':<30}"
        + "".join(f"{f'{n} {w:g} nm':>{width}}" for n, w in zip(names, info["wavelengths_nm"], strict=True))
    )
    for label, path in ROWS:
        lines.append(f"{label:<30}" + "".join(f"{_cell(_dig(info['paraxial'][n], path)):>{width}}" for n in names))
    return "\n".join(lines)


__all__ = ["ROWS", "channel_names", "format_info", "lens_info"]
