"""``lenssim.grad`` and ``lenssim.fit`` through the sensor (issue 27): with a [sensor], the frame is the
sensor's expected raw DN (:mod:`lenssim.sensor.expectation`) and its conversion gain, black level
and exposure are parameters.

- The frame equals the pipeline's raw with the temporal noise off (``shot_noise``, ``read_noise``)
  and ``quantisation = false``, the fixed patterns (PRNU, DSNU, rows and columns) and the dark
  signal on: measured ≤ 3.3e-7 relative (float32 rounding), for a Bayer, a three-colour and a
  monochrome sensor, and one whose radiometry is off (the input in photons).
- Each sensor gradient equals the central difference of the loss of the pipeline's own raw frames
  (``lenssim.render`` at ±h): measured ≤ 2.2e-5 relative.
- Recovery from a noisy raw frame (shot and read noise, 14-bit codes): the gain from 10 % off and the
  black level from 10 DN off, measured 4e-5 and 0.01 DN; with fx, c and k1 from the issue's
  start, a target of another seed, fx −0.002 %, c ≤ 0.006 px.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from markers import make_scene
from test_fit import PINHOLE as CAMERA_320
from test_grad import CAMERA, LENS, smooth_board

import lenssim

#: A Bayer CMOS with every deterministic part of the sensor on and its temporal noise off.
NOISE_FREE = {
    "preset": "nikon_d5100_cmos",
    "exposure_ms": 20.0,
    "prnu_pct": 1.0,
    "dsnu_e": 3.0,
    "dark_current_e_per_s": 50.0,
    "row_noise_dn": 1.0,
    "col_noise_dn": 1.5,
    "stages": {"shot_noise": False, "read_noise": False, "quantisation": False},
}
SENSOR_PARAMS = ["sensor.gain_dn_per_e", "sensor.black_level_dn", "sensor.exposure_ms"]
BOARD = Path(__file__).resolve().parents[2] / "scenes" / "checkerboard.toml"
PINHOLE = [
    *(key for key in CAMERA_320 if not key.startswith("render.")),
    'lens.distortion.model="opencv"',
    "lens.distortion.k1=-0.12",
    'sensor.preset="nikon_d5100_cmos"',
    "camera.f_number=4",
    "sensor.exposure_ms=15",
    "sensor.black_level_dn=600",
]


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return smooth_board(tmp_path_factory.mktemp("grad_sensor"))


def scene(board, sensor, **camera):
    extra = {"lens": LENS, "lights": [{"type": "constant", "radiance": 1.0}], "sensor": sensor}
    return make_scene({**CAMERA, "f_number": 4.0, **camera}, [board], spp=4, seed=3, extra=extra)


def _raw(s) -> np.ndarray:
    raw = np.asarray(lenssim.render(s).raw, np.float64)
    return raw if raw.ndim == 3 else raw[..., None]


@pytest.mark.parametrize(
    "sensor",
    [
        NOISE_FREE,
        {**NOISE_FREE, "stages": {**NOISE_FREE["stages"], "cfa": False}},  # three colours per pixel
        {**NOISE_FREE, "preset": "sony_icx285al", "blooming": False, "exposure_ms": 0.5},  # a monochrome CCD
        {**NOISE_FREE, "stages": {**NOISE_FREE["stages"], "radiometry": False}},  # the input is photons
    ],
    ids=["bayer", "three-colour", "mono", "photons"],
)
def test_the_frame_is_the_pipelines_raw_without_temporal_noise(board, sensor):
    s = scene(board, sensor)
    raw = _raw(s)
    assert 0 < raw.max() < s.sensor.dn_max  # no pixel at the ADC's ends: the expectation is the clip's
    frame = lenssim.grad(s, ["sensor.gain_dn_per_e"], np.zeros(raw.shape)).image
    assert frame.shape == raw.shape
    assert np.allclose(frame, raw, rtol=1e-6, atol=0.0)


def test_sensor_gradients_equal_the_pipelines_central_differences(board):
    s = scene(board, NOISE_FREE)
    other = {"gain_dn_per_e": s.sensor.gain_dn_per_e * 1.05, "black_level_dn": 20.0, "exposure_ms": 21.0}
    target = _raw(scene(board, {**NOISE_FREE, **other}))
    result = lenssim.grad(s, [*SENSOR_PARAMS, "camera.fx_px"], target)
    at = {"gain_dn_per_e": s.sensor.gain_dn_per_e, "black_level_dn": s.sensor.black_level_dn, "exposure_ms": 20.0}
    steps = {"gain_dn_per_e": 1e-3 * at["gain_dn_per_e"], "black_level_dn": 0.5, "exposure_ms": 0.02}

    def loss(key, h):
        return float(np.mean((_raw(scene(board, {**NOISE_FREE, **at, key: at[key] + h})) - target) ** 2))

    for key, h in steps.items():
        fd = (loss(key, h) - loss(key, -h)) / (2 * h)
        assert result.gradient[f"sensor.{key}"] == pytest.approx(fd, rel=1e-4), key
    assert result.gradient["camera.fx_px"] != 0.0  # the image's own parameters flow through the sensor


def test_fit_recovers_gain_and_black_level_from_a_noisy_raw_frame():
    truth = lenssim.load(BOARD, [*PINHOLE, "render.spp=16"])
    target = _raw(truth)  # shot and read noise, 14-bit codes
    gain = truth.sensor.gain_dn_per_e
    start = lenssim.load(
        BOARD, [*PINHOLE, "render.spp=16", f"sensor.gain_dn_per_e={gain * 1.1}", "sensor.black_level_dn=610"]
    )
    got = lenssim.fit(start, target, ["sensor.gain_dn_per_e", "sensor.black_level_dn"]).values
    assert got["sensor.gain_dn_per_e"] == pytest.approx(gain, rel=2e-4)
    assert got["sensor.black_level_dn"] == pytest.approx(600.0, abs=0.05)


def test_fit_recovers_the_camera_through_the_sensor():
    """The issue's start (fx +5 %, cx +10 px, k1 +0.05) on a raw frame of another seed, the gain 10 % off
    and the black level 10 DN off fitted alongside."""
    truth = lenssim.load(BOARD, [*PINHOLE, "render.spp=64", "render.seed=7"])
    target = _raw(truth)
    gain = truth.sensor.gain_dn_per_e
    start = lenssim.load(
        BOARD,
        [
            *PINHOLE,
            "render.spp=64",
            "camera.fx_px=430.5",
            "camera.principal_point_px=[171.15, 118.4]",
            "lens.distortion.k1=-0.07",
            f"sensor.gain_dn_per_e={gain * 1.1}",
            "sensor.black_level_dn=610",
        ],
    )
    params = [
        "camera.fx_px",
        "camera.principal_point_px",
        "lens.distortion.k1",
        "sensor.gain_dn_per_e",
        "sensor.black_level_dn",
    ]
    v = lenssim.fit(start, target, params).values
    assert v["camera.fx_px"] == pytest.approx(410.0, rel=1e-3)
    assert (
        abs(v["camera.principal_point_px.0"] - 161.15) <= 0.05 and abs(v["camera.principal_point_px.1"] - 118.4) <= 0.05
    )
    assert v["lens.distortion.k1"] == pytest.approx(-0.12, rel=0.02)
    assert v["sensor.gain_dn_per_e"] == pytest.approx(gain, rel=5e-3)


@pytest.mark.parametrize(
    "sensor, params, camera, words",
    [
        (None, ["sensor.gain_dn_per_e"], {}, "needs a \\[sensor\\]"),
        ({**NOISE_FREE, "blooming": True}, ["sensor.gain_dn_per_e"], {}, "blooming"),
    ],
)
def test_what_the_sensor_frame_does_not_differentiate_is_refused(board, sensor, params, camera, words):
    extra = {"lens": LENS, "lights": [{"type": "constant"}], **({"sensor": sensor} if sensor else {})}
    s = make_scene({**CAMERA, "f_number": 4.0, **camera}, [board], spp=4, extra=extra)
    with pytest.raises(ValueError, match=words):
        lenssim.grad(s, params, np.zeros((60, 80, 1)))


def test_the_focus_and_a_shutters_exposure_are_held_with_a_sensor(board):
    thin = {**CAMERA, "model": "thinlens", "f_number": 4.0, "focal_length_mm": 8.0, "focus_distance_m": 1.2}
    s = make_scene(thin, [board], spp=4, extra={"lights": [{"type": "constant"}], "sensor": NOISE_FREE})
    with pytest.raises(ValueError, match="not differentiable yet"):
        lenssim.grad(s, ["camera.focus_distance_m"], np.zeros((60, 80, 1)))
    shutter = {**CAMERA, "f_number": 4.0, "shutter": {"type": "global", "exposure_ms": 20.0}}
    sensor = {k: v for k, v in NOISE_FREE.items() if k != "exposure_ms"}
    s = make_scene(shutter, [board], spp=4, extra={"lights": [{"type": "constant"}], "sensor": sensor})
    with pytest.raises(ValueError, match="camera.shutter.exposure_ms"):
        lenssim.grad(s, ["sensor.exposure_ms"], np.zeros((60, 80, 1)))


def test_lenssim_fit_takes_a_raw_png_target(tmp_path):
    import json

    from lenssim.base.raw import write_raw_png
    from lenssim.cli import main

    small = [
        *PINHOLE,
        "camera.resolution=[160, 120]",
        "camera.fx_px=205",
        "camera.fy_px=203",
        "camera.principal_point_px=[80.6, 59.2]",
        "render.spp=4",
    ]
    truth = lenssim.load(BOARD, small)
    write_raw_png(tmp_path / "target_raw.png", lenssim.render(truth).raw)
    sets = [a for key in small for a in ("--set", key)]
    out = tmp_path / "fit"
    args = [
        "fit",
        str(BOARD),
        "--target",
        str(tmp_path / "target_raw.png"),
        "--params",
        "sensor.gain_dn_per_e,sensor.black_level_dn",
    ]
    gain = truth.sensor.gain_dn_per_e
    assert (
        main([*args, *sets, "--init", f"sensor.gain_dn_per_e={gain * 1.1}", "-o", str(out), "--quiet", "--no-plot"])
        == 0
    )
    fitted = json.loads((out / "fit.json").read_text())["fitted"]
    assert fitted["sensor.gain_dn_per_e"] == pytest.approx(gain, rel=1e-3)
    assert fitted["sensor.black_level_dn"] == pytest.approx(600.0, abs=1.5)  # measured +0.46 DN (19200 px of noise)
    assert '"sensor.gain_dn_per_e" = ' in (out / "fitted.toml").read_text()
    assert (
        main([*args[:-2], "--params", "sensor.gain_dn_per_e", "-o", str(tmp_path / "plain"), "--quiet"]) == 2
    )  # no [sensor]: one line
