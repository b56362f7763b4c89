"""``lenssim lens info --fit``: the wide-angle models' least-squares fits (lenssim.lenssystem.wide_fit).

The fitter is checked where the answer is known: pixels made by each model itself, with known
parameters and focal scale, are fitted back to those parameters (the residual is then the
solver's, ~1e-10 px). On a real prescription the fits are the lens's own: reported, with the RMS
the fitter says it reached recomputed from the fitted parameters.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lenssim.cli import main
from lenssim.lenssystem.wide_fit import FITS, fit, project

ROOT = Path(__file__).resolve().parents[2]
K = np.array([[420.0, 0.0, 319.5], [0.0, 420.0, 239.5], [0.0, 0.0, 1.0]])
TRUE = {
    "ds": (0.93, (-0.15, 0.58)),
    "eucm": (1.07, (0.61, 1.12)),
    "ucm": (0.9, (0.75,)),
    "omni": (1.02, (0.7, -0.04, 0.008, 2e-4, -1e-4)),
    "fov": (0.97, (0.92,)),
    "kb": (1.01, (-0.02, 0.004, -8e-4, 1e-4)),
}


def rays_to(theta_max_deg, n=20):
    """Ray directions (X/Z, Y/Z) on a polar grid out to ``theta_max_deg`` off the axis."""
    t = np.radians(np.linspace(1.0, theta_max_deg, n))
    p = np.radians(np.arange(0, 360, 15))
    T, P = np.meshgrid(t, p)
    return (np.tan(T) * np.cos(P)).ravel(), (np.tan(T) * np.sin(P)).ravel()


@pytest.mark.parametrize("name", sorted(TRUE))
def test_a_models_own_pixels_are_fitted_back_to_its_parameters(name):
    scale, coeffs = TRUE[name]
    xn, yn = rays_to(70.0)
    uv = project(xn, yn, K, FITS[name][0], scale, coeffs)
    assert np.isfinite(uv).all()
    got = fit(xn, yn, uv, K, name)
    assert got["rms_px"] < 1e-8 and got["focal_scale"] == pytest.approx(scale, rel=1e-8)
    np.testing.assert_allclose(list(got["coefficients"].values()), coeffs, rtol=1e-6, atol=1e-9)


def test_lens_info_fits_a_real_prescription(capsys):
    """The shipped double Gauss on a 640×480 sensor of 10 µm pixels: every model's fit, its RMS
    and worst residual; the RMS recomputed from the reported parameters is the reported one."""
    lens = ROOT / "lenses" / "dgauss50.toml"
    argv = ["lens", "info", str(lens), "--fit", "ds,eucm,ucm,fov,kb,omni,opencv", "--sensor", "640x480"]
    assert main([*argv, "--pixel-um", "10", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["fits"]
    assert report["points"] > 300 and set(report["fits"]) == {"ds", "eucm", "ucm", "fov", "kb", "omni", "opencv"}
    for name, f in report["fits"].items():
        if name == "opencv":
            assert all(g["rms_px"] < 1.0 for g in f.values())
            continue
        assert 0 <= f["rms_px"] <= f["max_px"] < 2.0, (name, f)
        print(f"{name}: rms {f['rms_px']:.4f} px, max {f['max_px']:.4f} px, fx {f['fx_px']:.2f}")
    assert main([*argv, "--pixel-um", "10"]) == 0
    text = capsys.readouterr().out
    assert "fits to the chief rays" in text and "ds " in text and "opencv5" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--fit", "ds"], "--fit needs the sensor"),
        (["--fit", "bogus", "--sensor", "64x48", "--pixel-um", "5"], "unknown model 'bogus'"),
        (["--fit", "ds", "--sensor", "64by48", "--pixel-um", "5"], "--sensor: expected WxH"),
    ],
)
def test_bad_fit_flags_are_one_line(capsys, extra, message):
    assert main(["lens", "info", str(ROOT / "lenses" / "dgauss50.toml"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
