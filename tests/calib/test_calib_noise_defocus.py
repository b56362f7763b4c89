"""The robustness check: with sensor noise and mild defocus, OpenCV still recovers K
within 1 % from lenssim's images (640×480, 10 views; the images are the sensor's developed
output, with shot noise, read noise, PRNU/DSNU and an out-of-focus thin lens)."""

import json
import os

import numpy as np
import pytest

from lenssim.camera import thinlens

cv2 = pytest.importorskip("cv2")

from test_calib import SCENE  # noqa: E402

DEFOCUS = ["camera.model=thinlens", "camera.focal_length_mm=6.0", "camera.f_number=2.0", "camera.focus_distance_m=0.75"]
NOISE = ["sensor.preset=sony_icx285al", "sensor.exposure_ms=0.2"]
SMALL = [
    "camera.resolution=[640, 480]",
    "camera.fx_px=550.0",
    "camera.fy_px=549.0",
    "camera.principal_point_px=[321.6, 239.3]",
    "render.spp=16",
]


def test_noise_and_mild_defocus_still_recover_K(tmp_path):
    from lenssim.calib import dataset, verify

    dataset.build(
        SCENE,
        tmp_path / "nd",
        views=10,
        scene_overrides=SMALL + DEFOCUS + NOISE,
        pose_overrides={"max_tilt_deg": 35.0},
        stream=open(os.devnull, "w"),
    )
    data = json.loads((tmp_path / "nd" / "dataset.json").read_text())
    # the images really are noisy and defocused
    frame = json.loads((tmp_path / "nd" / "images" / "0000.json").read_text())
    assert frame["sensor"]["read_noise_e"] > 0 and frame["sensor"]["frame"]["clipped_adc_high_px"] == 0
    pitch = frame["camera"]["physical"]["pixel_pitch_m"][0]
    cocs = []
    for view in data["views"]:
        z = float(np.asarray(view["t"])[2])
        cocs.append(thinlens.circle_of_confusion(z, 0.006, 2.0, 0.75) / pitch)
    assert max(cocs) > 0.5, cocs  # mild defocus: about a pixel
    rep = verify.verify(tmp_path / "nd")
    rows = {row["param"]: row for row in rep["cameras"][0]["table"]}
    print(verify.format_report(rep), "CoC px:", np.round(cocs, 2))
    assert abs(rows["fx"]["relative"]) < 0.01 and abs(rows["fy"]["relative"]) < 0.01
    assert abs(rows["cx"]["error"]) < 0.01 * 321.6 and abs(rows["cy"]["error"]) < 0.01 * 239.3
