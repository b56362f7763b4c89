"""``lenssim lens plot``: figures of a lens set up as a render sets it up (matplotlib, the
``plot`` extra).

:func:`plot_data` computes every figure's numbers with :mod:`lenssim.lenssystem.analysis` (no
matplotlib); :func:`write_plots` draws them and writes, as one file set (each file under a
temporary name, renamed into place together, ``lens_plot.json`` last; nothing under its final
name when anything fails; :mod:`lenssim.base.atomic`):

``layout.png``              the elements from their sags and semi-diameters, the stop, the sensor,
                            real-ray meridional fans at the three fields, one colour per wavelength
``spots.png``               spot diagrams at 0, 0.7 and 1.0 of the field, per wavelength, around
                            the primary wavelength's chief ray
``distortion.png``          distortion (%) vs field: real chief rays vs the paraxial image height
``illumination.png``        relative illumination vs field (with cos⁴θ for comparison)
``longitudinal_colour.png`` the paraxial focus shift vs wavelength, 450–700 nm
``mtf.png``                 the geometric MTF (ray-traced spot, no diffraction) at the three fields,
                            tangential and sagittal, at the primary wavelength
``lens_plot.json``          the files and every curve's numbers

The field: ``field_deg``, or the largest field angle whose real chief ray passes every clear
semi-diameter at every traced wavelength, at most 45°
(:func:`lenssim.lenssystem.analysis.full_field_deg`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lenssim.base.atomic import atomic_path, file_set
from lenssim.base.errors import UserError
from lenssim.base.jsonfile import write_json
from lenssim.lenssystem import analysis

FILES = ("layout.png", "spots.png", "distortion.png", "illumination.png", "longitudinal_colour.png", "mtf.png")
SUMMARY = "lens_plot.json"
#: The MTF curves' frequencies, cycles/mm.
MTF_MAX_PER_MM = 100.0
#: Samples of the curves over the field, and the rays of each fan in the layout.
CURVE_SAMPLES = 31
FAN_RAYS = 7


def check_available() -> None:
    """Raise a one-line UserError when matplotlib is missing."""

    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UserError(
            "lens plot needs matplotlib, which is not installed: pip install matplotlib "
            "(or pip install 'lenssim[plot]')"
        ) from None


def _rms_um(beam) -> float:
    """The flux-weighted RMS radius of a beam's spot about its centroid (µm)."""
    if len(beam.sensor_mm) == 0:
        return math.nan
    d = beam.sensor_mm - np.array(beam.centroid_mm)
    return float(np.sqrt(np.average(np.sum(d * d, axis=1), weights=beam.weights)) * 1e3)


def plot_data(lens, field_deg: float | None = None) -> dict:
    """Every figure's numbers for ``lens`` (a :class:`~lenssim.lenssystem.camera.LensSystemCamera`),
    the field up to ``field_deg`` (None: the lens's largest). Angles in degrees, lengths mm
    unless a key says otherwise."""
    full = analysis.full_field_deg(lens) if field_deg is None else float(field_deg)
    fields = [f * full for f in analysis.FIELD_FRACTIONS]
    angles = np.linspace(0.0, full, CURVE_SAMPLES)
    colour_nm = np.arange(analysis.COLOUR_RANGE_NM[0], analysis.COLOUR_RANGE_NM[1] + 0.1, 5.0)
    freqs = np.linspace(0.0, MTF_MAX_PER_MM, 51)
    wavelengths = sorted(set(lens.wavelengths_nm), reverse=True)
    spots = []
    for angle in fields:
        per_w = {}
        for w in wavelengths:
            b = analysis.beam(lens, angle, w, grid=64)
            per_w[w] = b
        primary = per_w[lens.primary_nm]
        ref = primary.chief_mm or (primary.centroid_mm if len(primary.sensor_mm) else (0.0, 0.0))
        spots.append(
            {
                "angle_deg": angle,
                "chief_mm": list(ref),
                "by_wavelength": [
                    {
                        "wavelength_nm": w,
                        "rays": int(len(b.sensor_mm)),
                        "rms_radius_um": _rms_um(b),
                        "points_um": ((b.sensor_mm - np.array(ref)) * 1e3),
                    }
                    for w, b in per_w.items()
                ],
            }
        )
    mtf = []
    for angle in fields:
        t, s = analysis.mtf_curves(lens, angle, freqs, grid=128)
        mtf.append({"angle_deg": angle, "tangential": t, "sagittal": s})
    return {
        "field_deg": full,
        "field_from": "--field-deg" if field_deg is not None else analysis.FIELD_FROM,
        "fields_deg": fields,
        "wavelengths_nm": list(lens.wavelengths_nm),
        "primary_nm": lens.primary_nm,
        "distortion": {"angle_deg": angles, "percent": analysis.distortion_percent(lens, angles)},
        "relative_illumination": {
            "angle_deg": angles,
            "value": analysis.relative_illumination(lens, angles),
            "cos4": np.cos(np.radians(angles)) ** 4,
        },
        "longitudinal_colour": {
            "wavelength_nm": colour_nm,
            "shift_mm": analysis.longitudinal_colour_mm(lens, colour_nm),
        },
        "mtf": {
            "frequency_per_mm": freqs,
            "fields": mtf,
            "definition": "geometric: |Fourier transform| of the line-spread function of the traced spot "
            "(no diffraction), primary wavelength",
        },
        "spots": spots,
    }


def wavelength_colour(nm: float) -> tuple[float, float, float]:
    """An sRGB-ish display colour for a wavelength (nm; after Bruton's piecewise-linear map)."""
    if nm < 440:
        r, g, b = (440 - nm) / 60, 0.0, 1.0
    elif nm < 490:
        r, g, b = 0.0, (nm - 440) / 50, 1.0
    elif nm < 510:
        r, g, b = 0.0, 1.0, (510 - nm) / 20
    elif nm < 580:
        r, g, b = (nm - 510) / 70, 1.0, 0.0
    elif nm < 645:
        r, g, b = 1.0, (645 - nm) / 65, 0.0
    else:
        r, g, b = 1.0, 0.0, 0.0
    clip = lambda v: float(min(1.0, max(0.0, v)))  # noqa: E731
    return clip(0.85 * r), clip(0.8 * g), clip(0.9 * b)


def _title(lens) -> str:
    p = lens.prescription
    focus = "∞" if not math.isfinite(lens.focus_distance_mm) else f"{lens.focus_distance_mm * 1e-3:g} m"
    return f"{p.name}: EFL {lens.efl_mm:.4g} mm, f/{lens.f_number:.3g}, focus {focus}"


def _draw_layout(plt, lens, data):
    p = lens.prescription
    fig, ax = plt.subplots(figsize=(10, 5), dpi=110)
    for outline in analysis.element_outlines(p):
        ax.fill(outline[:, 0], outline[:, 1], facecolor="#cfe3f3", edgecolor="#30506e", lw=1.0, zorder=2)
    for i, s in enumerate(p.surfaces):
        in_glass = s.medium.kind != "air" or (i > 0 and p.surfaces[i - 1].medium.kind != "air")
        if s.is_stop:
            z = p.vertex_z_mm()[i]
            outer = max(s.semi_diameter_mm, lens.stop_radius_mm) * 1.25
            for sign in (1, -1):
                ax.plot([z, z], [sign * lens.stop_radius_mm, sign * outer], color="black", lw=2.5, zorder=3)
        elif not in_glass:
            prof = analysis.surface_profile(p, i)
            ax.plot(prof[:, 0], prof[:, 1], color="#30506e", lw=0.8, zorder=2)
    z0 = p.vertex_z_mm()[0]
    length = max(lens.sensor_z_mm - z0, 1.0)
    lead = 0.15 * length
    heights = [0.0]
    for angle in data["fields_deg"]:
        for w in sorted(set(lens.wavelengths_nm), reverse=True):
            b = analysis.beam(lens, angle, w, grid=201, meridional=True, paths=True)
            if len(b.paths) == 0:
                continue
            pick = np.unique(np.linspace(0, len(b.paths) - 1, FAN_RAYS).round().astype(int))
            for path in b.paths[pick]:
                first = path[1]
                d = first - path[0]
                d = d / np.linalg.norm(d)
                start = first - d * ((first[2] - z0 + lead) / max(d[2], 1e-6))  # from z = −lead
                pts = np.vstack([start, path[1:]])
                ax.plot(pts[:, 2], pts[:, 1], color=wavelength_colour(w), lw=0.7, alpha=0.85, zorder=4)
        chief = analysis.chief_ray_image_mm(lens, angle)
        heights.append(0.0 if chief is None else abs(chief[1]))
    # the view: the elements and the chief rays' image heights (aberrated rays may leave it)
    h = max(max(heights), max(s.semi_diameter_mm for s in p.surfaces)) * 1.15
    ax.plot([lens.sensor_z_mm] * 2, [-h, h], color="dimgrey", lw=1.5, zorder=3)
    ax.axhline(0.0, color="grey", lw=0.5, ls="-.", zorder=1)
    for w in sorted(set(lens.wavelengths_nm), reverse=True):
        ax.plot([], [], color=wavelength_colour(w), label=f"{w:g} nm")
    front = min([z0] + [float(o[:, 0].min()) for o in analysis.element_outlines(p)])
    ax.set_xlim(front - 1.1 * lead, lens.sensor_z_mm + 0.03 * length)
    ax.set_ylim(-h, h)
    ax.set_aspect("equal")
    ax.set_xlabel("z (mm, lens frame: first vertex at 0)")
    ax.set_ylabel("y (mm)")
    fields = ", ".join(f"{a:.3g}°" for a in data["fields_deg"])
    ax.set_title(f"{_title(lens)}\nlayout with real-ray fans at {fields}; stop black, sensor grey", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def _draw_spots(plt, lens, data):
    fig, axes = plt.subplots(1, len(data["spots"]), figsize=(4 * len(data["spots"]), 4.4), dpi=110)
    for ax, spot in zip(np.atleast_1d(axes), data["spots"], strict=True):
        entries = [e for e in spot["by_wavelength"] if len(e["points_um"])]
        extent = max([1e-3] + [float(np.abs(e["points_um"]).max()) for e in entries])
        unit, scale = ("mm", 1e-3) if extent > 2000 else ("µm", 1.0)
        for entry in entries:
            pts = entry["points_um"] * scale
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                s=0.4,
                alpha=0.5,
                lw=0,
                color=wavelength_colour(entry["wavelength_nm"]),
                label=f"{entry['wavelength_nm']:g} nm: RMS {entry['rms_radius_um']:.3g} µm",
            )
        ax.set_xlim(-1.1 * extent * scale, 1.1 * extent * scale)
        ax.set_ylim(-1.1 * extent * scale, 1.1 * extent * scale)
        ax.set_aspect("equal")
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y − chief ray ({unit})")
        ax.set_title(f"{spot['angle_deg']:.3g}° (image height {spot['chief_mm'][1]:.4g} mm)", fontsize=10)
        ax.legend(fontsize=7, loc="upper right", markerscale=8)
    fig.suptitle(f"{_title(lens)}: spot diagrams on the sensor", fontsize=10)
    fig.tight_layout()
    return fig


def _curve(plt, lens, x, ys, xlabel, ylabel, title, ref=None):
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for y, style, label in ys:
        ax.plot(x, y, style, label=label)
    if ref is not None:
        ref(ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{_title(lens)}\n{title}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _figures(plt, lens, data) -> dict:
    d, ri, lc, mtf = data["distortion"], data["relative_illumination"], data["longitudinal_colour"], data["mtf"]
    primary = f"{lens.primary_nm:g} nm"

    def channel_lines(ax):
        for w in sorted(set(lens.wavelengths_nm)):
            ax.axvline(w, color=wavelength_colour(w), ls=":", lw=1.0)

    figs = {
        "layout.png": _draw_layout(plt, lens, data),
        "spots.png": _draw_spots(plt, lens, data),
        "distortion.png": _curve(
            plt,
            lens,
            d["angle_deg"],
            [(d["percent"], "-", f"real chief ray, {primary}")],
            "field angle (°)",
            "distortion (%)",
            "distortion: chief-ray height vs paraxial height S·tan θ (< 0 barrel)",
        ),
        "illumination.png": _curve(
            plt,
            lens,
            ri["angle_deg"],
            [(ri["value"], "-", f"real rays, {primary}"), (ri["cos4"], "--", "cos⁴θ")],
            "field angle (°)",
            "relative illumination E/E₀",
            "relative illumination (exit pupil's projected solid angle, vignetting included)",
        ),
        "longitudinal_colour.png": _curve(
            plt,
            lens,
            lc["wavelength_nm"],
            [(lc["shift_mm"] * 1e3, "-", "paraxial")],
            "wavelength (nm)",
            f"focus shift from {primary} (µm)",
            "longitudinal colour: paraxial image plane vs wavelength",
            ref=channel_lines,
        ),
    }
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    cmap = plt.get_cmap("viridis")
    for i, f in enumerate(mtf["fields"]):
        colour = cmap(0.85 * i / max(1, len(mtf["fields"]) - 1))
        ax.plot(mtf["frequency_per_mm"], f["tangential"], "-", color=colour, label=f"{f['angle_deg']:.3g}° T")
        ax.plot(mtf["frequency_per_mm"], f["sagittal"], "--", color=colour, label=f"{f['angle_deg']:.3g}° S")
    ax.set_xlabel("spatial frequency (cycles/mm)")
    ax.set_ylabel("modulation")
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
    ax.set_title(
        f"{_title(lens)}\ngeometric MTF (ray-traced spot, no diffraction), {primary}; T tangential, S sagittal",
        fontsize=10,
    )
    ax.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    figs["mtf.png"] = fig
    return figs


def summary(lens, data, folder: Path) -> dict:
    """``lens_plot.json``: the lens, its set-up, the files and the curves' numbers."""
    spots = [
        {
            "angle_deg": s["angle_deg"],
            "chief_ray_mm": s["chief_mm"],
            "by_wavelength": [{k: v for k, v in e.items() if k != "points_um"} for e in s["by_wavelength"]],
        }
        for s in data["spots"]
    ]
    return {
        "lens": {
            "name": lens.prescription.name,
            "source": lens.prescription.source,
            "citation": lens.prescription.citation,
        },
        "f_number": lens.f_number,
        "focus_distance_m": lens.focus_distance_mm * 1e-3,
        "efl_mm": lens.efl_mm,
        "sensor_z_mm": lens.sensor_z_mm,
        "stop_radius_mm": lens.stop_radius_mm,
        "files": {name: str(folder / name) for name in FILES},
        **{
            k: data[k]
            for k in (
                "field_deg",
                "field_from",
                "fields_deg",
                "wavelengths_nm",
                "distortion",
                "relative_illumination",
                "longitudinal_colour",
                "mtf",
            )
        },
        "spots": spots,
    }


def write_plots(lens, folder, field_deg: float | None = None) -> dict:
    """Compute (:func:`plot_data`), draw and write every figure and ``lens_plot.json`` into
    ``folder`` (which must exist) as one file set; returns the summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    data = plot_data(lens, field_deg)
    figs = _figures(plt, lens, data)
    out = summary(lens, data, folder)
    try:
        with file_set():
            for name in FILES:
                with atomic_path(folder / name) as tmp:
                    figs[name].savefig(tmp, format="png")
            write_json(folder / SUMMARY, out)
    finally:
        for fig in figs.values():
            plt.close(fig)
    return out


__all__ = ["FILES", "SUMMARY", "check_available", "plot_data", "summary", "wavelength_colour", "write_plots"]
