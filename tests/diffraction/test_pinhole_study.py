"""The pinhole study: ``lenssim dof --grid camera.pinhole_diameter_mm=…`` on scenes/pinhole_study.toml
(50 mm, 40 µm pixels, targets at 3 m, Fresnel diffraction, 4 spp).

Checked: the CSV's geometric blur d(1 + z'/z), N = z'/d, Airy 2.44 λN and Rayleigh 1.9·√(fλ) against
the closed forms; the measured 10–90 % edge rise against the same figure of the exact Fresnel PSF
⊗ pixel (within 3 %), and the measured optimum against that metric's own optimum.

The honest result: by the 10–90 % edge rise the sharpest pinhole is d ≈ 1.28·√(fλ), 0.68 of
Rayleigh's 1.9·√(fλ) (measured here: 0.213 mm vs 0.315 mm; the model 0.214 mm). Rayleigh's figure
is one criterion among several (the peak irradiance per flux gives 1.72·√(fλ), −9 %, see
tests/diffraction/test_fresnel.py); the test holds the measurement to the physics, not to 1.9.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.cli import main
from lenssim.diffraction import optics
from lenssim.dof import pinhole
from lenssim.dof.study import read_csv

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "scenes" / "pinhole_study.toml")
DIAMETERS_MM = [0.14, 0.17, 0.2, 0.23, 0.26, 0.3, 0.35]
F, LAM, Z, PITCH = 0.05, 550e-9, 3.0, 40e-6


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("pinhole")
    grid = "camera.pinhole_diameter_mm=" + ",".join(str(d) for d in DIAMETERS_MM)
    assert main(["dof", SCENE, "--grid", grid, "-o", str(out), "--progress", "none"]) == 0
    return out, read_csv(out / "dof.csv")


def test_columns_follow_the_closed_forms(study):
    out, rows = study
    assert len(rows) == len(DIAMETERS_MM) and (out / "dof.png").is_file()
    for r in rows:
        d = float(r["pinhole_diameter_mm"]) * 1e-3
        n = F / d
        assert float(r["working_f_number"]) == pytest.approx(n, rel=1e-5)
        # the edges are tilted 5°: across them the blur is the disk's (square pixels)
        assert float(r["predicted_px"]) == pytest.approx(d * (1 + F / Z) / PITCH, rel=1e-4)
        assert float(r["airy_mm"]) == pytest.approx(2.44 * LAM * n * 1e3, rel=1e-3)
        assert float(r["rayleigh_mm"]) == pytest.approx(1.9 * math.sqrt(F * LAM) * 1e3, rel=1e-5)
        assert float(r["edge_rise_px"]) == pytest.approx(float(r["model_edge_rise_px"]), rel=0.03)


def test_measured_optimum_is_the_metrics_own_optimum(study):
    _, rows = study
    d = np.array([float(r["pinhole_diameter_mm"]) for r in rows]) * 1e-3
    for target in ("edge",):
        rs = [r for r in rows if r["target"] == target]
        best = pinhole.optimum(d, [float(r["edge_rise_px"]) for r in rs])
        model = pinhole.optimum(d, [float(r["model_edge_rise_px"]) for r in rs])
        root = math.sqrt(F * LAM)
        rayleigh = float(optics.rayleigh_pinhole_diameter(F, LAM))
        print(
            f"{target}: measured optimum {best * 1e3:.4f} mm = {best / root:.3f} sqrt(f lambda), model "
            f"{model * 1e3:.4f} mm; Rayleigh {rayleigh * 1e3:.4f} mm; measured/Rayleigh {best / rayleigh:.3f}"
        )
        assert best == pytest.approx(model, rel=0.03)
        assert best / root == pytest.approx(1.28, abs=0.05)
        # by this criterion the optimum is a third below Rayleigh's 1.9: reported, not fudged
        assert 0.62 < best / rayleigh < 0.74


def test_summary_names_the_optimum_and_rayleigh(study, capsys):
    out, _ = study
    grid = "camera.pinhole_diameter_mm=" + ",".join(str(d) for d in DIAMETERS_MM)
    assert main(["dof", SCENE, "--grid", grid, "-o", str(out), "--progress", "none", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "sharpest pinhole by the 10-90 % edge rise" in text and "Rayleigh" in text
