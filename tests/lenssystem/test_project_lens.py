"""lenssim.project through a lens system, the truth's opencv_fit, and lenssim calib with a real
lens (corner truth traced through it; calib verify's per-model table)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from scene_toml import CONSTANT_1, checker_rect, lens_camera, scene_toml

import lenssim
from lenssim.base import jsonfile
from lenssim.lenssystem import chief, fit, spot
from lenssim.lenssystem.image_points import lens_points_mm

LENSES = Path(__file__).resolve().parents[2] / "lenses"

SCENE = scene_toml(
    {"spp": 1, "seed": 3, "max_depth": 2},
    lens_camera("dgauss50.toml", [32, 24], 1000.0, 4.0, 0.75),
    objects=[checker_rect((0.3, 0.2, 1.0))],
    lights=[CONSTANT_1],
    blank=True,
)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 32 × 24 (32 × 24 mm sensor), 1-spp render through the 50 mm double Gauss (model glasses with
    dispersion), and its truth read back from JSON text as the .json file holds it."""
    tmp = tmp_path_factory.mktemp("lens")
    shutil.copy(LENSES / "dgauss50.toml", tmp / "dgauss50.toml")
    (tmp / "scene.toml").write_text(SCENE)
    scene = lenssim.load(tmp / "scene.toml")
    result = lenssim.render(scene)
    return scene, json.loads(jsonfile.dumps(result.truth))


def board_points():
    gx, gy = np.meshgrid(np.linspace(-0.15, 0.15, 7), np.linspace(-0.1, 0.1, 5))
    return np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])


def test_project_round_trips_through_the_written_truth(rendered):
    scene, truth = rendered
    lens, cam = scene.camera.lens_system, scene.camera
    world = np.vstack([board_points(), [[0.0, 0.0, -2.0]]])  # the last one behind the camera
    from_truth = lenssim.project(world, truth)
    from_camera = lenssim.project(world, cam)
    pp = (cam.K[0, 2], cam.K[1, 2])
    direct = chief.sensor_to_pixel(
        chief.chief_rays(lens, lens.wavelengths_nm[1], lens_points_mm(lens, cam.to_camera(world))).sensor_mm,
        pp,
        cam.pixel_pitch_m,
    )
    assert from_truth.shape == (len(world), 2)
    assert np.isnan(from_truth[-1]).all() and np.isfinite(from_truth[:-1]).all()
    assert np.abs(from_truth[:-1] - direct[:-1]).max() < 1e-9
    assert np.abs(from_camera[:-1] - direct[:-1]).max() < 1e-9
    # the lens is not the pinhole: barrel at the board's corners (measured 0.062 px, 1-mm pixels)
    pinhole = cam.project(world[:-1])
    assert 0.03 < np.abs(from_truth[:-1] - pinhole).max() < 0.1


def test_project_detail_gives_chief_and_centroid_per_channel(rendered):
    scene, truth = rendered
    lens, cam = scene.camera.lens_system, scene.camera
    world = board_points()
    out = lenssim.project(world, truth, detail=True)
    assert sorted(out) == ["B", "G", "R"]
    pts = lens_points_mm(lens, cam.to_camera(world))
    for i, name in enumerate("RGB"):
        entry = out[name]
        assert entry["wavelength_nm"] == lens.wavelengths_nm[i]
        assert entry["chief_px"].shape == entry["centroid_px"].shape == (len(world), 2)
        assert np.abs(entry["chief_px"] - lenssim.project(world, truth, channel=name)).max() == 0
        centroid, _ = spot.spot_centroids(lens, lens.wavelengths_nm[i], pts)
        ref = chief.sensor_to_pixel(centroid, (cam.K[0, 2], cam.K[1, 2]), cam.pixel_pitch_m)
        assert np.abs(entry["centroid_px"] - ref).max() < 1e-9
    # lateral colour: R and B land apart at the corner (dispersion of the model glasses; measured 1.1e-4 px)
    corner = np.argmax(np.hypot(*(out["G"]["chief_px"] - cam.K[:2, 2]).T))
    assert 5e-5 < np.hypot(*(out["R"]["chief_px"][corner] - out["B"]["chief_px"][corner])) < 3e-4


def test_project_detail_for_a_model_without_spots_is_its_projection(rendered):
    scene, truth = rendered
    pinhole = dict(truth["camera"], model="pinhole")
    world = board_points()
    out = lenssim.project(world, pinhole, detail=True)
    ideal = lenssim.project(world, pinhole)
    for name in "RGB":
        assert out[name]["wavelength_nm"] is None
        assert np.array_equal(out[name]["chief_px"], ideal) and np.array_equal(out[name]["centroid_px"], ideal)


def test_truth_holds_the_best_opencv_fit(rendered):
    scene, truth = rendered
    cam = scene.camera
    entry = truth["lens"]["system"]["opencv_fit"]
    assert np.allclose(entry["K"], cam.K) and entry["grid"] == [24, 18]
    assert entry["object_depth_m"] == pytest.approx(0.75)
    assert entry["points"] == {"R": 432, "G": 432, "B": 432}
    for name in "RGB":
        models = entry["channels"][name]
        assert [len(models[m]["dist_coeffs"]) for m in ("opencv5", "opencv8", "opencv14")] == [5, 8, 14]
        assert models["opencv14"]["rms_px"] <= models["opencv8"]["rms_px"] * (1 + 1e-6) + 1e-9  # (the ridge)
        assert models["opencv8"]["rms_px"] <= models["opencv5"]["rms_px"] * (1 + 1e-6) + 1e-9
        assert models["opencv5"]["max_px"] >= models["opencv5"]["rms_px"]
    # on the in-focus plane, inside the image, the fitted model follows project() within its max residual
    lens = cam.lens_system
    world = board_points() * [0.6, 0.6, 1.0]
    pc = cam.to_camera(world)
    g = entry["channels"]["G"]["opencv5"]
    model = fit.project_normalised(pc[:, 0] / pc[:, 2], pc[:, 1] / pc[:, 2], cam.K, g["dist_coeffs"])
    traced = lenssim.project(world, truth)
    assert np.abs(pc[:, 2] - 0.75).max() < 1e-12 and lens.focus_distance_mm == pytest.approx(750.0)
    assert np.hypot(*(model - traced).T).max() <= g["max_px"] * 1.01 + 1e-9


CALIB = scene_toml(
    {"spp": 8, "seed": 1, "max_depth": 2},
    lens_camera("dgauss50.toml", [480, 360], 66.6667, 8.0, 0.8),
    lights=[CONSTANT_1],
    blank=True,
    tables={
        "calib": {"views": 3, "seed": 0},
        "calib.target": {"type": "checkerboard", "cols": 9, "rows": 6, "square_mm": 30.0, "border": 1},
        "calib.poses": {"max_tilt_deg": 30.0, "margin_px": 10.0, "distance_m": [0.7, 0.9]},
    },
)


def test_calib_dataset_through_a_lens_system(tmp_path):
    """The corners' truth is traced through the lens (G spot centroids; chief hits alongside) and
    calib verify reports the 5-, 8- and 14-coefficient models against the truth's fit."""
    pytest.importorskip("cv2")
    from lenssim.calib import dataset, verify
    from lenssim.frame.projection import project_truth

    shutil.copy(LENSES / "dgauss50.toml", tmp_path / "dgauss50.toml")
    (tmp_path / "calib.toml").write_text(CALIB)
    data = dataset.build(tmp_path / "calib.toml", tmp_path / "ds", stream=open(os.devnull, "w"), exr=False)
    obj = np.asarray(data["target"]["object_points"])
    cam = data["cameras"][0]
    assert "centroids" in data["image_points_definition"]
    dist = cam["distortion"]
    fit_g5 = cam["lens"]["system"]["opencv_fit"]["channels"]["G"]["opencv5"]
    assert dist["model"] == "opencv" and dist["dist_coeffs"] == fit_g5["dist_coeffs"] and "fit" in dist["source"]
    for v in cam["views"]:
        vt = jsonfile.read_json(tmp_path / "ds" / (v["image"][:-4] + ".json"))
        traced = project_truth(obj, vt, detail=True)
        assert np.abs(np.asarray(v["image_points"]) - traced["G"]["centroid_px"]).max() < 1e-9
        assert np.abs(np.asarray(v["image_points_chief"]) - traced["G"]["chief_px"]).max() < 1e-9
        assert sorted(v["image_points_per_channel"]) == ["B", "G", "R"]
        assert v["n_visible"] == len(obj)
    rep = verify.verify(tmp_path / "ds")
    r = rep["cameras"][0]
    assert r["views_detected"] == 3
    assert r["detection_mean_px"] < 0.3  # measured 0.21 px at 480 × 360, 8 spp: the detector's noise, no bias
    rows = {m["model"]: m for m in r["lens_system_models"]}
    assert sorted(rows) == ["opencv14", "opencv5", "opencv8"]
    fits = cam["lens"]["system"]["opencv_fit"]["channels"]["G"]
    for name, m in rows.items():
        assert m["truth_fit_rms_px"] == fits[name]["rms_px"] and len(m["dist"]) == fit.MODELS[name]
        assert 0 < m["rms_px"] < 0.4
    text = verify.format_report(rep)
    assert "lens system: how well each OpenCV model fits" in text and "opencv14" in text


@pytest.mark.parametrize("name", ["dgauss50.toml", "dgauss.50mm.dat", "cooke-triplet.toml", "ac254-050-a.zmx"])
def test_prescription_from_truth_inverts_truth(name):
    """Catalog glasses (their formula and coefficients), model glasses, and V_d = inf (written "inf")
    come back equal from the truth's JSON text."""
    from lenssim.lenssystem.prescription import Prescription
    from lenssim.lenssystem.readers import load_lens

    p = load_lens(LENSES / name)
    back = Prescription.from_truth(json.loads(jsonfile.dumps(p.truth())))
    assert back.truth() == p.truth()
    assert [s.medium for s in back.surfaces] == [s.medium for s in p.surfaces]
    assert back.indices(587.56) == p.indices(587.56)
