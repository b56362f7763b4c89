"""End to end through `lenssim render`: [lens] and [sensor] tables in a scene file.

The distorted checkerboard is detected by OpenCV (an outside reference) and compared with
lenssim.project(points, truth) read back from the written .json; the truth's coefficients
reproduce cv2.projectPoints.
"""

import json

import numpy as np
import pytest
from scene_toml import CONSTANT_1, checker_rect, pinhole, scene_toml

import lenssim
from lenssim.base import exr
from lenssim.cli import main

SCENE = "\n" + scene_toml(
    {"spp": 64, "seed": 3},
    pinhole(
        [800, 600],
        [0.03, 0.05, -0.42],
        [0.0, 0.0, 0.0],
        fx_px=700.0,
        fy_px=690.0,
        principal_point_px=[403.7, 296.2],
        f_number=4.0,
    ),
    objects=[
        checker_rect(color0=0.04, color1=0.85),
        {
            "type": "rectangle",
            "position": [0.0, 0.0, 0.001],
            "scale": [0.3, 0.25, 1.0],
            "rotation_deg": [0.0, 180.0, 0.0],
            "material": {"type": "diffuse", "reflectance": 0.85},
        },
    ],
    lights=[CONSTANT_1],
    tables={"lens.distortion": {"model": "opencv", "k1": -0.22, "k2": 0.06, "p1": 0.0008, "p2": -0.0005}},
    blank=True,
)

# 10 × 7 squares of 30 mm: 9 × 6 inner corners in the board plane z = 0 (world).
CORNERS_WORLD = np.array([[-0.12 + 0.03 * i, -0.075 + 0.03 * j, 0.0] for j in range(6) for i in range(9)])


def test_distorted_checkerboard_corners_match_truth(tmp_path):
    cv2 = pytest.importorskip("cv2")
    scene = tmp_path / "cb.toml"
    scene.write_text(SCENE)
    assert main(["render", str(scene), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    truth = json.loads((tmp_path / "out" / "cb.json").read_text())
    assert truth["lens"]["distortion"]["dist_coeffs"][:5] == [-0.22, 0.06, 0.0008, -0.0005, 0.0]
    channels, _ = exr.read_exr(tmp_path / "out" / "cb.exr")
    gray = channels["RGB"].mean(axis=2)
    img8 = np.clip(gray / gray.max() * 255.0, 0, 255).round().astype(np.uint8)
    ok, found = cv2.findChessboardCornersSB(img8, (9, 6), flags=cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_EXHAUSTIVE)
    assert ok
    found = found.reshape(-1, 2).astype(np.float64)
    predicted = lenssim.project(CORNERS_WORLD, truth)
    d = np.linalg.norm(found[:, None, :] - predicted[None, :, :], axis=2)
    err = d.min(axis=1)
    assert len(set(d.argmin(axis=1))) == 54
    print(f"distorted checkerboard: corner error mean {err.mean():.4f} px, max {err.max():.4f} px")
    assert err.mean() <= 0.03 and err.max() <= 0.1, (err.mean(), err.max())
    # the truth's coefficients are OpenCV's: cv2.projectPoints gives the same pixels
    R, t = np.array(truth["camera"]["R"]), np.array(truth["camera"]["t"])
    rvec, _ = cv2.Rodrigues(R)
    cv_uv, _ = cv2.projectPoints(
        CORNERS_WORLD, rvec, t, np.array(truth["camera"]["K"]), np.array(truth["lens"]["distortion"]["dist_coeffs"])
    )
    np.testing.assert_allclose(cv_uv.reshape(-1, 2), predicted, atol=1e-6)
    # without the distortion the corners would be far off: the test can fail
    ideal = lenssim.project(CORNERS_WORLD, truth["camera"])
    assert np.abs(ideal - predicted).max() > 3.0


def test_sensor_outputs_through_render(tmp_path):
    text = SCENE.split("[lens.distortion]")[0] + '\n[sensor]\npreset = "nikon_d5100_cmos"\nexposure_ms = 20\n'
    text = (
        text.replace("spp = 64", "spp = 4")
        .replace("[800, 600]", "[200, 150]")
        .replace("fx_px = 700.0", "fx_px = 175.0")
        .replace("fy_px = 690.0", "fy_px = 172.5")
        .replace("[403.7, 296.2]", "[100.9, 74.1]")
    )
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    assert main(["render", str(scene), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    names = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert names == ["s.exr", "s.json", "s.png", "s_raw.png", "s_raw.tiff"]
    from lenssim.base.raw import read_raw

    dn = read_raw(tmp_path / "o" / "s_raw.tiff")
    assert dn.shape == (150, 200) and dn.dtype == np.uint16
    np.testing.assert_array_equal(read_raw(tmp_path / "o" / "s_raw.png"), dn)
    truth = json.loads((tmp_path / "o" / "s.json").read_text())
    frame = truth["sensor"]["frame"]
    assert frame["mean_dn"] == pytest.approx(dn.mean(), rel=1e-9)
    assert frame["clipped_adc_high_px"] == int((dn == 2**14 - 1).sum())
    channels, _ = exr.read_exr(tmp_path / "o" / "s.exr")
    assert channels["electrons"].shape == (150, 200)
    # the camera equation: mean electrons scale with the exposure and 1/N²
    text2 = text.replace("f_number = 4.0", "f_number = 8.0")
    scene.write_text(text2)
    assert main(["render", str(scene), "-o", str(tmp_path / "o2"), "--quiet"]) == 0
    frame2 = json.loads((tmp_path / "o2" / "s.json").read_text())["sensor"]["frame"]
    assert frame2["mean_photoelectrons_e"] == pytest.approx(frame["mean_photoelectrons_e"] / 4, rel=1e-6)


def test_sensor_needs_f_number(tmp_path, capsys):
    text = (
        SCENE.split("[lens.distortion]")[0].replace("f_number = 4.0\n", "") + '\n[sensor]\npreset = "sony_icx285al"\n'
    )
    text = text.replace("[800, 600]", "[40, 30]")
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    assert main(["render", str(scene), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    assert "camera.f_number" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.parametrize("preset,n_channels", [("sony_icx285al", 1), ("nikon_d5100_cmos", 3)])
def test_spectral_variant_renders_sensor_colours_with_specfilm(tmp_path, preset, n_channels):
    # In a spectral variant each EXR channel is one sensor colour's detected-photon radiance
    # ∫ L(λ)·QE(λ)·T_k(λ)·λ/(hc) dλ (Mitsuba's specfilm); the sensor then only applies the
    # camera equation: mean photo-electrons = π/(4N²) · pixel area · fill factor · T · mean(channel).
    text = (
        SCENE.split("[lens.distortion]")[0]
        .replace("spp = 64", "spp = 4\nspectral = true")
        .replace("[800, 600]", "[80, 60]")
        .replace("fx_px = 700.0", "fx_px = 70.0")
        .replace("fy_px = 690.0", "fy_px = 69.0")
        .replace("[403.7, 296.2]", "[40.4, 29.6]")
        .replace("radiance = 1.0", "radiance = 5e-4")
    )
    text += f'\n[sensor]\npreset = "{preset}"\nexposure_ms = 10\n'
    scene = tmp_path / "sp.toml"
    scene.write_text(text)
    assert main(["render", str(scene), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    truth = json.loads((tmp_path / "o" / "sp.json").read_text())
    assert truth["render"]["variant"].endswith("spectral")
    assert len(truth["channels"]) == n_channels
    channels, _ = exr.read_exr(tmp_path / "o" / "sp.exr")
    signal = channels["RGB"] if n_channels == 3 else channels["Y"][..., None]
    sensor = truth["sensor"]
    g = np.pi / (4 * 4.0**2) * (sensor["pixel_pitch_um"] * 1e-6) ** 2 * sensor["fill_factor"] * 0.01
    if n_channels == 3:  # the Bayer mosaic samples one colour per pixel: RGGB
        mosaic = np.empty(signal.shape[:2])
        mosaic[0::2, 0::2], mosaic[0::2, 1::2] = signal[0::2, 0::2, 0], signal[0::2, 1::2, 1]
        mosaic[1::2, 0::2], mosaic[1::2, 1::2] = signal[1::2, 0::2, 1], signal[1::2, 1::2, 2]
        expected = g * mosaic.mean()
    else:
        expected = g * signal.mean()
    assert expected > 100  # a real signal, not a rounding residue
    assert sensor["frame"]["mean_photoelectrons_e"] == pytest.approx(expected, rel=1e-3)
