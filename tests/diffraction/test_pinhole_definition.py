"""The pinhole study by the definition, Rayleigh's own criterion (Phil. Mag. 31 (1891) 87): the peak
irradiance per unit flux of a point's image. ``lenssim dof --grid camera.pinhole_diameter_mm=…`` on
scenes/pinhole_definition.toml (50 mm, 10 µm pixels, a point at 100 m inside one pixel, Fresnel
diffraction).

Checked: the measured peak per flux and its disk-equivalent diameter D_eq = 2/√(π·peak) against the
exact Fresnel PSF box-integrated over the same pixel (measured: D_eq 0.13–0.36 % below it, the
render putting a sub-pixel point into one pixel and the stage giving the PSF at that pixel's
centre, whose peak is 0.2–0.7 % above the pixel's mean); the measured optimum (parabola in ln d)
against the model's (measured 0.2852 mm vs 0.2849 mm) and against tan x = 2x, d = 1.7228·√(λ z_eff);
and against Rayleigh's 1.9·√(fλ): measured 0.905 of it (−9.5 %; the theory −9.35 % at 100 m), inside
the issue's 10 %, though only by 0.5 %.
"""

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from lenssim.cli import main
from lenssim.diffraction import fresnel, optics
from lenssim.dof import pinhole
from lenssim.dof.study import read_csv

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "pinhole_definition.toml"
DIAMETERS_MM = [0.2, 0.23, 0.26, 0.275, 0.29, 0.305, 0.32, 0.36]
GRID = "camera.pinhole_diameter_mm=" + ",".join(str(d) for d in DIAMETERS_MM)
F, LAM, Z, PITCH = 0.05, 550e-9, 100.0, 10e-6


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("definition")
    assert main(["dof", str(SCENE), "--grid", GRID, "-o", str(out), "--progress", "none"]) == 0
    rows = [r for r in read_csv(out / "dof.csv") if r["target"] == "point"]
    assert len(rows) == len(DIAMETERS_MM) and (out / "dof.png").is_file()
    return out, rows


def column(rows, name):
    return np.array([float(r[name]) for r in rows])


def test_point_definition_matches_the_exact_fresnel_psf(study):
    _, rows = study
    peak, model = column(rows, "peak_per_flux_mm2"), column(rows, "model_peak_per_flux_mm2")
    deq, model_deq = column(rows, "d_eq_um"), column(rows, "model_d_eq_um")
    assert deq == pytest.approx(2.0 / np.sqrt(np.pi * peak) * 1e3, rel=1e-4)  # µm from mm⁻²
    assert model_deq == pytest.approx(2.0 / np.sqrt(np.pi * model) * 1e3, rel=1e-4)
    assert np.all(np.abs(deq / model_deq - 1.0) < 0.005), deq / model_deq - 1.0
    # the model itself: per unit flux in the 161² frame (the PSF's tail beyond it leaves it: 1–3 %);
    # per unit flux, a 10 µm pixel's mean is within 1 % of the closed-form peak sin²x/x
    frame = SimpleNamespace(width=161, height=161, pixel_pitch_m=(PITCH, PITCH))
    for d, m in zip(column(rows, "pinhole_diameter_mm") * 1e-3, model, strict=True):
        inside = pinhole.frame_energy_fraction(
            frame, (80.0, 80.0), lambda r, d=d: fresnel.irradiance_per_flux(r, LAM, d, F, Z)
        )
        assert 0.95 < inside < 0.995
        assert m * 1e6 * inside == pytest.approx(fresnel.peak_per_flux(LAM, d, F, Z), rel=0.01)


def test_definition_optimum_vs_model_and_rayleigh(study):
    _, rows = study
    d = column(rows, "pinhole_diameter_mm") * 1e-3
    best = pinhole.optimum(d, column(rows, "d_eq_um"), log_d=True)
    model = pinhole.optimum(d, column(rows, "model_d_eq_um"), log_d=True)
    z_eff = float(fresnel.effective_distance(F, Z))
    theory = fresnel.PEAK_OPTIMUM_FACTOR * math.sqrt(LAM * z_eff)
    rayleigh = float(optics.rayleigh_pinhole_diameter(F, LAM))
    print(
        f"definition optimum: measured {best * 1e3:.4f} mm = {best / math.sqrt(F * LAM):.4f} sqrt(f lambda), "
        f"model {model * 1e3:.4f} mm, tan x = 2x {theory * 1e3:.4f} mm; measured/Rayleigh {best / rayleigh:.4f}"
    )
    assert best == pytest.approx(model, rel=0.03)
    assert model == pytest.approx(theory, rel=0.01)  # grid vertex and 10 µm pixel integration
    assert abs(best / rayleigh - 1.0) < 0.10
    assert best / rayleigh == pytest.approx(1.7228 / 1.9, abs=0.01)  # −9.3 %: Rayleigh's 1.9 is rounded up


def test_summary_names_both_criteria_by_target(study, capsys):
    out, _ = study
    assert main(["dof", str(SCENE), "--grid", GRID, "-o", str(out), "--progress", "none", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "point: sharpest pinhole by the definition" in text and "measured / Rayleigh 0.9" in text


def test_points_and_edges_in_one_scene_is_one_line_exit_2(tmp_path, capsys):
    edge = (ROOT / "scenes" / "pinhole_study.toml").read_text()
    point = SCENE.read_text().split("[[objects]]", 1)[1]
    scene = tmp_path / "both.toml"
    scene.write_text(edge + "\n[[objects]]" + point)
    out = tmp_path / "out"
    assert (
        main(["dof", str(scene), "--grid", "camera.pinhole_diameter_mm=0.2,0.3", "-o", str(out), "--progress", "none"])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "point targets need a scene without slanted edges" in err[0]
    assert not out.exists()
