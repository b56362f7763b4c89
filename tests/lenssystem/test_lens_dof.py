"""``lenssim dof`` through a real lens: the paraxial thick-lens blur (lenssim.dof.thick) against a
y–nu trace, and rendered blur against it, against the thin lens of the same EFL and f-number,
and against an independent real-ray spot.

References written here: the blur of the paraxial marginal ray (lenssim.lenssystem.paraxial's
y–nu trace from the object point through the edge of the entrance pupil, read at the paraxial
image of the focus plane), not the closed formula; and the real-ray spot of the object point
(rays drawn uniformly over a disk 1.5× the entrance pupil, traced through the prescription with
its stop; its equivalent uniform-disk diameter 2·(σ_x + σ_y), the disk's LSF having variance
R²/4), not the renderer's pupil bounds, sampling or the ESF fit.

Measured (seeded renders, so these repeat): the double Gauss (m_p = 1.07) on the axis, 4 m and
0.3 m targets focused at 0.5 m: measured/predicted − 1 = +0.37 % / −0.35 % at f/8 and
+1.43 % / −1.23 % at f/4 (spherical aberration, growing as the aperture squared; the real-ray
spot: +0.55 % / −0.51 % and +1.81 % / −1.34 %); measured vs real-ray spot within 0.4 %. The
telephoto (m_p = 0.72) at f/32, a target at 1.1 m focused at 1.0 and 1.2 m: measured/predicted
− 1 = +0.64 % / −0.89 %, while the thin lens of its EFL and f-number is 13.2 % / 10.4 % low.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import lenssim
from lenssim.cli import main
from lenssim.dof import table, thick
from lenssim.lenssystem import paraxial
from lenssim.lenssystem.camera import focus_lens
from lenssim.lenssystem.readers import load_lens
from lenssim.lenssystem.trace import trace_numpy

ROOT = Path(__file__).resolve().parents[2]
LENSES = ROOT / "lenses"
RGB_NM = (610.0, 550.0, 465.0)

SCENE = """\
[render]
spp = {spp}
seed = 0
max_depth = 2

[camera]
model = "lens"
lens_file = "{lens}"
resolution = [{w}, {h}]
pixel_pitch_um = 25.0
f_number = 8.0
focus_distance_m = {focus}
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
up = [0.0, 1.0, 0.0]
"""

TARGET = """
[[objects]]
name = "{name}"
type = "rectangle"
position = [{x}, 0.0, {z}]
rotation_deg = [0.0, 180.0, 5.0]
scale = {scale}
material = {{ type = "diffuse", reflectance = 0.0 }}
emitter = {{ radiance = 1.0 }}
"""


def write_scene(folder: Path, lens: str, targets, w: int, h: int, focus: float, spp: int = 256) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(LENSES / lens, folder / lens)
    text = SCENE.format(spp=spp, lens=lens, w=w, h=h, focus=focus)
    text += "".join(TARGET.format(name=n, x=x, z=z, scale=s) for n, x, z, s in targets)
    path = folder / "scene.toml"
    path.write_text(text)
    return path


def focused(lens_file: str, f_number: float, focus_m: float):
    prescription = load_lens(LENSES / lens_file, source=lens_file)
    return focus_lens(prescription, RGB_NM, f_number, focus_m, 32, 24, (20e-6, 20e-6), (15.5, 11.5))


def y_nu_blur_mm(lens, depth_m: float, focus_m: float) -> tuple[float, float]:
    """(blur diameter at the paraxial image of the focus plane, that plane's z): the y–nu
    marginal ray from the on-axis point at camera depth ``depth_m`` through the edge of the
    entrance pupil."""
    p = lens.prescription
    n = np.array(p.indices(lens.primary_nm))
    entrance, _ = paraxial.pupils(p, n, stop_semi_diameter_mm=lens.stop_radius_mm)
    z_object = entrance.position_z_mm - depth_m * 1e3
    u0 = 0.5 * entrance.diameter_mm / (entrance.position_z_mm - z_object)
    ray = paraxial.trace(p, n, -u0 * z_object, u0)
    image = paraxial.conjugate(p, n, focus_m * 1e3 - entrance.position_z_mm)
    return 2.0 * abs(ray.height_at(image.image_z_mm, -1)), image.image_z_mm


def real_spot_mm(lens, point_m, rays: int = 200_000, seed: int = 0) -> float:
    """The equivalent uniform-disk diameter 2·(σ_x + σ_y) of the real-ray spot on the sensor of
    the camera-frame point ``point_m`` (rays uniform over a disk 1.5× the entrance pupil: equal
    power each for these small angles; the stop and the semi-diameters block the rest)."""
    p = lens.prescription
    n = np.array(p.indices(lens.primary_nm))
    entrance, _ = paraxial.pupils(p, n, stop_semi_diameter_mm=lens.stop_radius_mm)
    rng = np.random.default_rng(seed)
    r = 0.75 * entrance.diameter_mm * np.sqrt(rng.random(rays))
    phi = 2 * math.pi * rng.random(rays)
    aim = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full(rays, entrance.position_z_mm)])
    origin = lens.lens_from_camera_mm([point_m])[0]
    d = aim - origin
    d /= np.linalg.norm(d, axis=1)[:, None]
    pts, dirs, alive = trace_numpy(p, lens.primary_nm, np.tile(origin, (rays, 1)), d, False, lens.stop_radius_mm)
    pts, dirs = pts[alive], dirs[alive]
    hit = pts + dirs * ((lens.sensor_z_mm - pts[:, 2]) / dirs[:, 2])[:, None]
    return 2.0 * (hit[:, 0].std() + hit[:, 1].std())


# ----------------------------------------------------------------------------- the formula
@pytest.mark.parametrize(
    "lens_file,f_number,depth_m,focus_m",
    [
        ("dgauss.50mm.dat", 2.8, 4.0, 0.5),
        ("dgauss.50mm.dat", 8.0, 0.3, 0.5),
        ("dgauss50.toml", 4.0, 2.0, 1.4),
        ("telephoto.250mm.dat", 8.0, 1.1, 1.0),
        ("telephoto.250mm.dat", 16.0, 3.0, 1.2),
        ("wide.22mm.dat", 4.0, 0.2, 0.6),
        ("cooke-triplet.toml", 11.0, 5.0, 0.8),
    ],
)
def test_thick_lens_blur_is_the_paraxial_marginal_ray(lens_file, f_number, depth_m, focus_m):
    """c = A·f·|z − z_f|/(z·(s_f − f)) = A·f·|z − z_f|/(z·(z_f − f/m_p)) is the y–nu marginal
    ray's blur at the paraxial image of the focus plane, which is where the camera's real-ray
    focus put the sensor; z_P − z_EP = f·(1 − 1/m_p), m_p = D_XP/D_EP the signed paraxial pupil
    magnification."""
    lens = focused(lens_file, f_number, focus_m)
    optics = thick.from_lens(lens)
    c_ynu, image_z = y_nu_blur_mm(lens, depth_m, focus_m)
    assert image_z == pytest.approx(lens.sensor_z_mm, abs=2e-4)
    assert optics.blur_m(depth_m, focus_m) * 1e3 == pytest.approx(c_ynu, rel=1e-9)
    f, m_p = optics.efl_m, optics.pupil_magnification
    n = np.array(lens.prescription.indices(lens.primary_nm))
    assert m_p == pytest.approx(paraxial.pupil_magnification(lens.prescription, n), rel=1e-9)
    assert optics.principal_offset_m == pytest.approx(f * (1 - 1 / m_p), rel=1e-9, abs=1e-12)
    assert optics.f_number == pytest.approx(f_number, rel=1e-5)
    c = optics.entrance_pupil_diameter_m * f * abs(depth_m - focus_m) / (depth_m * (focus_m - f / m_p))
    assert optics.blur_m(depth_m, focus_m) == pytest.approx(c, rel=1e-9)
    # the thin lens of the same EFL and f-number differs by (z_f − f)/(z_f − f/m_p)
    ratio = thick.thin_lens_blur_m(depth_m, f, f_number, focus_m) / optics.blur_m(depth_m, focus_m)
    assert ratio == pytest.approx((focus_m - f / m_p) / (focus_m - f), rel=1e-5)


def test_depth_of_field_limits_solve_the_blur():
    """near/far: c(z) = c at both limits; with m_p = 1 they are the thin-lens table's."""
    optics = thick.from_lens(focused("telephoto.250mm.dat", 11.0, 2.0))
    coc = 30e-6
    near, far = optics.near_limit_m(2.0, coc), optics.far_limit_m(2.0, coc)
    assert near < 2.0 < far < math.inf
    assert optics.blur_m(near, 2.0) == pytest.approx(coc, rel=1e-10)
    assert optics.blur_m(far, 2.0) == pytest.approx(coc, rel=1e-10)
    assert optics.far_limit_m(200.0, coc) == math.inf  # beyond the hyperfocal distance
    assert optics.blur_m(10.0, math.inf) == pytest.approx(optics.entrance_pupil_diameter_m * optics.efl_m / 10.0)
    symmetric = thick.LensOptics(0.05, 0.05 / 2.8, 0.05 / 2.8, 0.0, 550.0)
    for s in (0.7, 3.0, 40.0):
        assert symmetric.near_limit_m(s, coc) == pytest.approx(table.near_limit(s, 0.05, 2.8, coc), rel=1e-12)
        assert symmetric.far_limit_m(s, coc) == pytest.approx(table.far_limit(s, 0.05, 2.8, coc), rel=1e-12)


def test_optics_from_the_truth_equal_the_lens_s():
    from lenssim.lenssystem.truth import system_truth

    lens = focused("dgauss50.toml", 4.0, 1.4)
    truth = json.loads(json.dumps(system_truth(lens)))
    a, b = thick.from_truth(truth), thick.from_lens(lens)
    for field in ("efl_m", "entrance_pupil_diameter_m", "exit_pupil_diameter_m", "principal_offset_m", "wavelength_nm"):
        assert getattr(a, field) == pytest.approx(getattr(b, field), rel=1e-12), field
    with pytest.raises(lenssim.base.errors.UserError, match="lens.system.paraxial"):
        thick.from_truth({}, "f.json")


# ----------------------------------------------------------------------------- rendered
def run_dof(scene: Path, out: Path, *flags) -> list[dict]:
    assert main(["dof", str(scene), *flags, "-o", str(out), "--progress", "none", "--no-sheet"]) == 0
    with open(out / "dof.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def key(row):
    return float(row["f_number"]), float(row["focus_m"]), row["target"]


@pytest.fixture(scope="module")
def dgauss(tmp_path_factory):
    """The double Gauss, two targets near the axis (±1.7°) at 4 m and 0.3 m, focused at 0.5 m."""
    folder = tmp_path_factory.mktemp("dgauss")
    scene = write_scene(
        folder, "dgauss.50mm.dat", [("edge_far", 0.12, 4.0, 0.08), ("edge_near", -0.009, 0.3, 0.004)], 256, 160, 0.5
    )
    rows = run_dof(scene, folder / "out", "--f-number", "4,8")
    return scene, folder / "out", {key(r): r for r in rows}


def test_csv_has_both_predictions_and_the_lens_s_numbers(dgauss):
    scene, out, rows = dgauss
    assert len(rows) == 4 and (out / "dof.png").is_file()
    for r in rows.values():
        truth = json.loads((out / f"{r['frame']}.json").read_text())
        g = truth["lens"]["system"]["paraxial"]["G"]
        f, a = g["efl_mm"] * 1e-3, g["entrance_pupil"]["diameter_mm"] * 1e-3
        m_p = g["exit_pupil"]["diameter_mm"] / g["entrance_pupil"]["diameter_mm"]
        z, s = float(r["depth_m"]), truth["camera"]["physical"]["focus_distance_m"]
        pitch = truth["camera"]["physical"]["pixel_pitch_m"][0]
        assert float(r["efl_mm"]) == pytest.approx(f * 1e3, rel=1e-5)  # 6 digits in the CSV
        assert float(r["pupil_magnification"]) == pytest.approx(m_p, rel=1e-5)
        # the edges are 5° off the pixel grid: square pixels, so the edge normal does not matter
        assert float(r["predicted_px"]) == pytest.approx(a * f * abs(z - s) / (z * (s - f / m_p)) / pitch, rel=1e-4)
        assert float(r["thin_lens_px"]) == pytest.approx(a * f * abs(z - s) / (z * (s - f)) / pitch, rel=1e-4)
        assert float(r["f_number"]) == pytest.approx(truth["lens"]["system"]["state"]["f_number"])


def test_double_gauss_blur_at_large_defocus_is_the_paraxial_one(dgauss):
    """At f/8 the measured blur (18–25 px) is within 1.2 % of predicted_px (measured: +0.37 %,
    −0.35 %)."""
    _, _, rows = dgauss
    for target in ("edge_far", "edge_near"):
        r = rows[(8.0, 0.5, target)]
        assert float(r["measured_px"]) == pytest.approx(float(r["predicted_px"]), rel=0.012), target


def test_double_gauss_departs_by_its_spherical_aberration_as_the_real_rays_do(dgauss):
    """The departure from the paraxial blur grows with the aperture (third order: ×4 from f/8 to
    f/4; measured ×2.2–3.9 over seeds and kernels, f/8's departure being small beside the edge
    fit's noise), larger behind the focus and smaller in front, and the measured
    blur is the real-ray spot's within 1 % (measured ≤ 0.4 %) at both apertures."""
    scene, _, rows = dgauss
    for target, sign in (("edge_far", 1), ("edge_near", -1)):
        departure = {
            n: float(rows[(n, 0.5, target)]["measured_px"]) / float(rows[(n, 0.5, target)]["predicted_px"]) - 1
            for n in (4.0, 8.0)
        }
        assert sign * departure[8.0] > 0 and sign * departure[4.0] > 1.8 * sign * departure[8.0], (target, departure)
    points = {"edge_far": (0.12, 0.0, 4.0), "edge_near": (-0.009, 0.0, 0.3)}
    for n in (4.0, 8.0):
        lens = lenssim.load(scene, overrides=[f"camera.f_number={n}"]).camera.lens_system
        for target, point in points.items():
            spot_px = real_spot_mm(lens, point) / 25e-3
            assert float(rows[(n, 0.5, target)]["measured_px"]) == pytest.approx(spot_px, rel=0.01), (n, target)


def test_telephoto_blur_follows_the_pupil_magnification_not_the_thin_lens(tmp_path):
    """The telephoto's exit pupil is 0.72× its entrance pupil: focused close (1.0 and 1.2 m), its
    blur is the thick-lens one (measured +0.64 %, −0.89 % at f/32) and the thin lens of its EFL
    and f-number is 10–16 % low."""
    scene = write_scene(tmp_path, "telephoto.250mm.dat", [("edge_1.1m", 0.0, 1.1, 0.003)], 160, 160, 1.0)
    rows = run_dof(scene, tmp_path / "out", "--f-number", "32", "--focus-m", "1.0,1.2")
    assert len(rows) == 2
    for r in rows:
        measured, predicted, thin = (float(r[k]) for k in ("measured_px", "predicted_px", "thin_lens_px"))
        assert float(r["pupil_magnification"]) == pytest.approx(0.717, abs=1e-3)
        assert measured == pytest.approx(predicted, rel=0.025), r["focus_m"]
        assert measured / thin - 1 > 0.08, r["focus_m"]


def test_dof_refuses_a_model_it_cannot_measure(tmp_path, capsys):
    scene = write_scene(tmp_path, "dgauss.50mm.dat", [("edge_a", 0.0, 1.0, 0.01)], 32, 24, 1.0, spp=1)
    text = (
        scene.read_text().replace('model = "lens"', 'model = "pinhole"').replace('lens_file = "dgauss.50mm.dat"\n', "")
    )
    text = text.replace("f_number = 8.0\n", "f_number = 8.0\nfocal_length_mm = 50.0\n")
    scene.write_text(text)
    assert main(["dof", str(scene), "--f-number", "4,8", "-o", str(tmp_path / "out"), "--progress", "none"]) == 2
    err = capsys.readouterr().err
    assert '"thinlens" or "lens"' in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
