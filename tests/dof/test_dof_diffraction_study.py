"""``lenssim dof`` with the Airy stage on: scenes/dof_diffraction.toml (16 mm thin lens, 4 µm pixels,
128 × 96 px, 64 spp), f/2.8…f/22, a target in focus at 1.0 m and one at 0.8 m.

References computed here, independently of the CSV: the working f-number N·s/(s − f) (Gauss),
the Airy diameter from the first zero of J1 (scipy.special.jn_zeros), the thin-lens CoC.
Stated tolerances (measured at 64 spp in the comment beside each):
- the geometric part (disk ⊗ Airy fit) of the defocused target within 2.5 % where c ≥ 1.5× the
  Airy diameter (f/2.8–f/5.6);
- the measured total (plain disk fit: the disk-equivalent diameter) within 2 % of √(c² + a²)
  where c ≥ 3 a, and between 0.62 and 1.03 of it everywhere: the quadrature rule with the
  2.44 λN first-ring diameter overstates the disk-equivalent blur up to 1/0.64× where
  diffraction dominates (a pure Airy pattern is a disk of ~1.6 λN, tests/dof/test_dof_diffraction_fit.py);
- the measured total within 2 % of the exact model's disk-equivalent diameter (``model_total_px``)
  for the defocused target at f/2.8–f/5.6;
- the crossover: the defocused target's total blur is least at f/5.6 or f/8 and ≥ 1.3× that at
  f/2.8 and at f/22; the in-focus target's grows with N.
"""

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import jn_zeros

from lenssim.cli import main
from lenssim.dof.study import read_csv

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "scenes" / "dof_diffraction.toml")
F_NUMBERS = [2.8, 4, 5.6, 8, 11, 16, 22]
AIRY_FACTOR = 2 * jn_zeros(1, 1)[0] / np.pi  # 2.4393: Airy diameter / (λN)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("dofd")
    rc = main(
        [
            "dof",
            SCENE,
            "--f-number",
            ",".join(map(str, F_NUMBERS)),
            "--spp",
            "64",
            "-o",
            str(out),
            "--progress",
            "none",
            "--no-sheet",
        ]
    )
    assert rc == 0
    rows = read_csv(out / "dof.csv")
    assert len(rows) == 2 * len(F_NUMBERS)
    return out, rows


def by_target(rows, target):
    return sorted((r for r in rows if r["target"] == target), key=lambda r: float(r["f_number"]))


def test_columns_against_independent_formulas(study):
    out, rows = study
    assert (out / "dof.png").is_file()
    for r in rows:
        truth = json.loads((out / f"{r['frame']}.json").read_text())
        phys = truth["camera"]["physical"]
        f, n, s, p = phys["focal_length_m"], phys["f_number"], phys["focus_distance_m"], phys["pixel_pitch_m"][0]
        n_w = n / ((1 / f - 1 / s) * f)  # image distance / aperture diameter
        assert float(r["working_f_number"]) == pytest.approx(n_w, rel=1e-5)
        assert float(r["wavelength_nm"]) == pytest.approx(550.0)
        airy_m = AIRY_FACTOR * 550e-9 * n_w
        assert float(r["airy_mm"]) == pytest.approx(airy_m * 1e3, rel=1e-4)
        assert float(r["airy_px"]) == pytest.approx(airy_m / p, rel=1e-3)
        c = float(r["predicted_px"])
        assert float(r["combined_px"]) == pytest.approx(math.hypot(c, airy_m / p), rel=1e-3)


def test_geometric_part_is_recovered_where_defocus_leads(study):
    _, rows = study
    tested = 0
    for r in by_target(rows, "edge_0.8m"):
        c, a = float(r["predicted_px"]), float(r["airy_px"])
        if c >= 1.5 * a:
            tested += 1
            err = float(r["measured_geometric_px"]) / c - 1
            # −0.9, −1.4, −1.5 %
            assert abs(err) < 0.025, f"f/{r['f_number']}: geometric {r['measured_geometric_px']} vs c {c}"
    assert tested == 3


def test_total_blur_tracks_the_quadrature_combination(study):
    _, rows = study
    for r in rows:
        c, a = float(r["predicted_px"]), float(r["airy_px"])
        ratio = float(r["measured_px"]) / float(r["combined_px"])
        assert 0.62 <= ratio <= 1.03, f"{r['target']} f/{r['f_number']}: {ratio:.3f}"  # 0.642–1.004
        assert float(r["total_vs_combined_pct"]) == pytest.approx(100 * (ratio - 1), abs=0.01)  # CSV rounding
        if c >= 3 * a:
            assert abs(ratio - 1) < 0.02  # +0.4 % (f/2.8), −0.3 % (f/4)


def test_total_blur_matches_the_exact_model_where_defocus_leads(study):
    _, rows = study
    for r in by_target(rows, "edge_0.8m"):
        if float(r["f_number"]) <= 5.6:
            ratio = float(r["measured_px"]) / float(r["model_total_px"])
            assert abs(ratio - 1) < 0.02, f"f/{r['f_number']}: {ratio:.4f}"  # −0.8, −1.3, −1.2 %
            assert float(r["total_vs_model_pct"]) == pytest.approx(100 * (ratio - 1), abs=0.01)


def test_the_crossover_is_visible(study):
    _, rows = study
    total = {float(r["f_number"]): float(r["measured_px"]) for r in by_target(rows, "edge_0.8m")}
    best = min(total, key=total.get)
    assert best in (5.6, 8)
    assert total[2.8] > 1.3 * total[best] and total[22] > 1.3 * total[best]
    focus = [float(r["measured_px"]) for r in by_target(rows, "edge_1.0m")]
    assert all(b > a for a, b in itertools.pairwise(focus))  # the in-focus target: diffraction alone


def test_no_geometric_blur_appears_where_diffraction_leads(study):
    _, rows = study
    for r in by_target(rows, "edge_1.0m"):
        if float(r["f_number"]) >= 8:
            assert float(r["measured_geometric_px"]) < 0.3, f"f/{r['f_number']}"
    r8 = next(r for r in by_target(rows, "edge_0.8m") if float(r["f_number"]) == 8)
    assert abs(float(r8["measured_geometric_px"]) / float(r8["predicted_px"]) - 1) < 0.05


def test_without_diffraction_the_columns_stay_blank(tmp_path, capsys):
    out = tmp_path / "off"
    assert (
        main(
            [
                "dof",
                SCENE,
                "--f-number",
                "2.8",
                "--spp",
                "16",
                "--set",
                "lens.diffraction.model=none",
                "-o",
                str(out),
                "--progress",
                "none",
                "--no-sheet",
                "--no-plot",
            ]
        )
        == 0
    )
    rows = read_csv(out / "dof.csv")
    for col in (
        "working_f_number",
        "airy_px",
        "airy_mm",
        "combined_px",
        "measured_geometric_px",
        "geometric_error_pct",
        "total_vs_combined_pct",
        "model_total_px",
        "total_vs_model_pct",
    ):
        assert all(r[col] == "" for r in rows), col
    assert "|measured/predicted − 1|" in capsys.readouterr().out


def test_frame_diffraction_reads_the_truth_entry():
    from lenssim.dof.study import frame_diffraction

    entry = {
        "model": "airy",
        "aperture": {"shape": "circle"},
        "working_f_number": 8.13,
        "channels": [{"wavelength_m": 610e-9}, {"wavelength_m": 550e-9}, {"wavelength_m": 465e-9}],
    }
    fd = frame_diffraction({"diffraction": entry})
    assert fd.working_f_number == 8.13 and fd.green_wavelength_m == 550e-9
    assert fd.model((4e-6, 4e-6)).lambda_n_m == pytest.approx((610e-9 * 8.13, 550e-9 * 8.13, 465e-9 * 8.13))
    assert frame_diffraction({}) is None
    assert frame_diffraction({"diffraction": {**entry, "model": "none"}}) is None
    assert frame_diffraction({"diffraction": {**entry, "aperture": {"shape": "polygon"}}}) is None
