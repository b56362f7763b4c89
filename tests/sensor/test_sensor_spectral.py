"""Spectral variants: Mitsuba's specfilm with lenssim's QE responses renders detected-photon radiance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lenssim.sensor.pipeline import Optics, simulate
from lenssim.sensor.qe import specfilm_responses

H_PLANCK, C_LIGHT = 6.62607015e-34, 299792458.0


def test_specfilm_channel_is_photon_counting_integral(ccd):
    mi = pytest.importorskip("mitsuba")
    from scipy.integrate import quad

    previous = mi.variant()
    try:
        mi.set_variant("scalar_spectral")
    except Exception:  # pragma: no cover - variant not built
        pytest.skip("scalar_spectral variant unavailable")
    try:
        wl, f = specfilm_responses(ccd.qe, list(ccd.filters))[0]
        l_lambda = 1e-3  # W m^-2 sr^-1 nm^-1, flat
        scene = mi.load_dict(
            {
                "type": "scene",
                "integrator": {"type": "path"},
                "emitter": {"type": "constant", "radiance": {"type": "uniform", "value": l_lambda}},
                "sensor": {
                    "type": "perspective",
                    "fov": 30,
                    "film": {
                        "type": "specfilm",
                        "width": 8,
                        "height": 8,
                        "rfilter": {"type": "box"},
                        "ch0": {
                            "type": "irregular",
                            "wavelengths": ",".join(f"{w:.6f}" for w in wl),
                            "values": ",".join(f"{v:.9e}" for v in f),
                        },
                    },
                    "sampler": {"type": "independent", "sample_count": 256},
                },
            }
        )
        img = np.array(mi.render(scene), dtype=np.float64)
    finally:
        if previous:
            mi.set_variant(previous)
    # ∫ L_λ QE(λ) λ/(hc) dλ over 360-830 nm with λ in nm (specfilm integrates over nm)
    expected = quad(
        lambda x: l_lambda * float(ccd.qe(x * 1e-9)) * x * 1e-9 / (H_PLANCK * C_LIGHT),
        360,
        830,
        points=[w * 1e9 for w in ccd.qe.wavelength_m if 360e-9 < w < 830e-9],
        limit=400,
    )[0]
    assert img.mean() == pytest.approx(expected, rel=1e-5)  # measured 1.3e-6
    # the sensor takes that image as detected-photon radiance: electrons = π/(4N²)·A·T·value
    cfg = dataclasses.replace(ccd, stages={k: False for k in ccd.stages} | {"radiometry": True, "qe": True})
    fr = simulate(img[..., :1].astype(np.float32), cfg, Optics(2.0, spectral=True), 0.01)
    g = np.pi / 16 * (6.45e-6) ** 2 * 0.01
    assert fr.stats["mean_photoelectrons_e"] == pytest.approx(g * img.mean(), rel=1e-7)  # measured 2.5e-8 (float32)
