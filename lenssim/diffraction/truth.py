"""The truth's ``diffraction`` entry: what the stage applied, measured from the PSF it applied.

::

    "diffraction": {
      "model": "airy", "aperture": {"shape": "circle" | "polygon", "blades", "rotation_rad", "diameter_m"},
      "sensor_distance_m", "working_f_number",
      "pixel_pitch_m": [p_x, p_y]          # of the image the PSF was applied to (warp: the ideal one)
      "applied_to": "output image" | "supersampled ideal image (before the lens warp)",
      "edge_mode": "margin", "method": ..., "config": {the validated table},
      "margin": {"px": [m_x, m_y],          # rendered beyond each side (pixels of the applied image)
                 "m": [d_x, d_y],            # the same on the sensor
                 "energy_asked": margin_energy, "energy_left_out": [T_x, T_y],  # beyond a straight edge
                 "capped": bool, "max_render_area", "rendered_size_px": [W', H']},
      "channels": [{"channel": "R", "wavelength_m" (the weighted mean), "band_m": [lo, hi] | null,
                    "band_integrated": bool, "wavelengths_m"/"weights" (band samples),
                    "fwhm_m", "fwhm_px", "first_zero_radius_m", "first_zero_radius_px",   # measured,
                                                                 # optical PSF (before the pixel)
                    "pixel_integrated": {"fwhm_m", "fwhm_px", "first_minimum_radius_m" | null, ...},
                    "airy_first_zero_radius_m" (1.22 λN), "airy_fwhm_m" (1.029 λN)}],
      "psf_file": "<stem>_psf.exr"          # only with write_psf (a name relative to the frame's folder)
    }

Pixels in ``*_px`` are those of the applied image; metres are on the sensor.
"""

from __future__ import annotations

import math

from lenssim.diffraction import optics
from lenssim.diffraction.psf import measure

CHANNEL_NAMES = ("R", "G", "B")
METHOD = (
    "Fraunhofer PSF |FT pupil|^2 applied exactly through its OTF (no truncation) to the rendered image, "
    "whose pixels the render already box-integrated (so no second pixel sinc); FFT on the host (scipy.fft)"
)


EDGE_MODE = (
    "margin: the frame rendered with a margin around it (zero beyond), convolved, and cropped; no "
    "mirror, so light leaves the frame and comes in from beyond it"
)


def margin_truth(plan, cfg, margin_px, rendered_px) -> dict:
    """The ``margin`` entry: ``plan`` (a :class:`lenssim.diffraction.margin.MarginPlan`), the
    pixels per side and the rendered (W, H) the image step saw (None before it ran)."""
    return {
        "px": None if margin_px is None else [int(m) for m in margin_px],
        "m": [float(d) for d in plan.distance_m],
        "energy_asked": cfg.margin_energy,
        "energy_left_out": [float(t) for t in plan.left_out],
        "capped": bool(plan.capped),
        "max_render_area": cfg.max_render_area,
        "rendered_size_px": None if rendered_px is None else [int(v) for v in rendered_px],
        "meaning": "energy_left_out: the fraction of the PSF's energy beyond a straight edge at the margin's "
        "distance (x: the left and right edges, y: the top and bottom ones), what a uniform scene's "
        "edge pixel misses; capped: max_render_area cut the margin, "
        "so it leaves out more than energy_asked",
    }


def _px(value_m, pitch):
    return None if value_m is None or not math.isfinite(value_m) else value_m / pitch


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def diffraction_truth(stage) -> dict:
    """The entry of a :class:`lenssim.diffraction.stage.DiffractionStage` after its ``apply``."""

    g = stage.geometry
    ap = g.aperture
    out = {
        "model": stage.cfg.model,
        "aperture": {
            "shape": "circle" if ap.is_circle else "polygon",
            "blades": ap.blades,
            "rotation_rad": ap.rotation_rad,
            "diameter_m": g.diameter_m,
            "convention": "circle, or the regular polygon of circumdiameter diameter_m with vertices at "
            "rotation_rad + k*2pi/blades (camera frame, from +x towards +y)",
        },
        "sensor_distance_m": g.sensor_distance_m,
        "working_f_number": g.f_number,
        "edge_mode": EDGE_MODE,
        "method": METHOD,
        "config": stage.cfg.to_truth(),
    }
    if stage.margin is not None:
        out["margin"] = margin_truth(stage.margin, stage.cfg, stage.margin_px, stage.rendered_px)
    if stage.applied is None:
        return out
    otfs, pitch, spectra = stage.applied
    p = min(pitch)
    out["pixel_pitch_m"] = list(pitch)
    out["applied_to"] = stage.applied_to
    channels = []
    names = CHANNEL_NAMES if len(spectra) == 3 else ("Y",) * len(spectra)
    for c, (otf, spec) in enumerate(zip(otfs, spectra, strict=True)):
        lam = spec.mean_wavelength_m
        m = measure(otf, pitch)
        opt, pix = m["optical"], m["pixel"]
        entry = {
            "channel": names[c],
            "wavelength_m": lam,
            "band_m": None if spec.band_m is None else list(spec.band_m),
            "band_integrated": len(spec.wavelengths_m) > 1,
        }
        if len(spec.wavelengths_m) > 1:
            entry["band_samples"] = len(spec.wavelengths_m)
        entry.update(
            {
                "fwhm_m": _num(opt["fwhm_m"]),
                "fwhm_px": _px(opt["fwhm_m"], p),
                "first_zero_radius_m": _num(opt["first_minimum_m"]),
                "first_zero_radius_px": _px(opt["first_minimum_m"], p),
                "pixel_integrated": {
                    "fwhm_m": _num(pix["fwhm_m"]),
                    "fwhm_px": _px(pix["fwhm_m"], p),
                    "first_minimum_radius_m": _num(pix["first_minimum_m"]),
                    "first_minimum_radius_px": _px(pix["first_minimum_m"], p),
                },
                "airy_first_zero_radius_m": float(optics.airy_first_zero_radius(lam, g.f_number)),
                "airy_first_zero_radius_px": float(optics.airy_first_zero_radius(lam, g.f_number)) / p,
                "airy_fwhm_m": float(optics.airy_fwhm(lam, g.f_number)),
            }
        )
        channels.append(entry)
    out["channels"] = channels
    out["measured"] = (
        "fwhm: diameter of the disk with the area above half the peak; first_zero_radius: first minimum "
        "of the azimuthal mean; on samples lambda*N/24 apart of the applied OTF, before the pixel "
        "(pixel_integrated: after the box over one pixel)"
    )
    if stage.psf_file is not None:
        out["psf_file"] = stage.psf_file
    return out
