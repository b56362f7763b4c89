"""``lenssim.fit`` (issue 27): the intrinsics and the OpenCV k1 recovered from an image by
Levenberg–Marquardt on the image residual (the scene's ideal render held, coarse to fine), from a
start 5 % off in fx, 10 px off in cx and 0.05 off in k1.

- A target lenssim rendered (the lens stage's frame at the true values, another seed): the
  issue's bounds, fx 0.1 %, c 0.05 px, k1 1 % (measured −0.002 %, −0.006 / +0.001 px, 0.39 %).
- A target lenssim did not warp: a pinhole render resampled by OpenCV's own model (every pixel's
  undistorted position by ``cv2.undistortPoints``, then ``cv2.remap``) for k1 = +0.08: measured fx
  −0.067 %, fy −0.08 %, c −0.004 / +0.003 px, k1 +1.0 % (OpenCV's bilinear resampling of the
  pinhole image against lenssim's footprint); bounds twice that.
The pose is not fitted (not differentiable yet)."""

from __future__ import annotations

import numpy as np
import pytest

import lenssim

PINHOLE = [
    "camera.resolution=[320, 240]",
    "camera.fx_px=410",
    "camera.fy_px=406.25",
    "camera.principal_point_px=[161.15, 118.4]",
    "render.spp=64",
]
BOARD = "scenes/checkerboard.toml"


def _load(overrides):
    from pathlib import Path

    return lenssim.load(Path(__file__).resolve().parents[2] / BOARD, overrides)


def test_fit_recovers_the_camera_lenssim_rendered():
    truth = [*PINHOLE, 'lens.distortion.model="opencv"', "lens.distortion.k1=-0.12"]
    target = lenssim.render(_load([*truth, "render.seed=7"]), stages=["lens_warp"]).image
    start = _load(
        [*truth, "camera.fx_px=430.5", "lens.distortion.k1=-0.07", "camera.principal_point_px=[171.15, 118.4]"]
    )
    result = lenssim.fit(start, target, ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1"])
    v = result.values
    assert v["camera.fx_px"] == pytest.approx(410.0, rel=1e-3)
    assert (
        abs(v["camera.principal_point_px.0"] - 161.15) <= 0.05 and abs(v["camera.principal_point_px.1"] - 118.4) <= 0.05
    )
    assert v["lens.distortion.k1"] == pytest.approx(-0.12, rel=0.01)
    assert result.start["camera.fx_px"] == pytest.approx(430.5)
    assert result.history[-1][1] < result.history[0][1]


def test_fit_recovers_a_camera_from_opencvs_own_distortion():
    cv2 = pytest.importorskip("cv2")
    W, H = 320, 240
    K = np.array([[410.0, 0.0, 161.15], [0.0, 406.25, 118.4], [0.0, 0.0, 1.0]])
    dist = np.array([0.08, 0.0, 0.0, 0.0, 0.0])
    ideal = lenssim.render(_load([*PINHOLE, "render.seed=7"])).image
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    undistorted = cv2.undistortPoints(np.stack([u.ravel(), v.ravel()], -1)[:, None], K, dist, P=K)[:, 0]
    mx = undistorted[:, 0].reshape(H, W).astype(np.float32)
    my = undistorted[:, 1].reshape(H, W).astype(np.float32)
    target = cv2.remap(ideal, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    start = _load(
        [
            *PINHOLE,
            'lens.distortion.model="opencv"',
            "lens.distortion.k1=0.03",
            "camera.fx_px=430.5",
            "camera.principal_point_px=[171.15, 118.4]",
        ]
    )
    params = ["camera.fx_px", "camera.fy_px", "camera.principal_point_px", "lens.distortion.k1"]
    got = lenssim.fit(start, target, params).values
    assert got["camera.fx_px"] == pytest.approx(410.0, rel=2e-3) and got["camera.fy_px"] == pytest.approx(
        406.25, rel=2e-3
    )
    assert (
        abs(got["camera.principal_point_px.0"] - 161.15) <= 0.05
        and abs(got["camera.principal_point_px.1"] - 118.4) <= 0.05
    )
    assert got["lens.distortion.k1"] == pytest.approx(0.08, rel=0.02)


PA = (-0.31, 0.08, -0.02)


def _lensfun_flat_field(size, pa):
    """A flat field of ones vignetted by Lensfun itself (``apply_color_modification`` with
    ``reverse``: × (1 + k1 r² + k2 r⁴ + k3 r⁶)), for a sensor matching the calibration (its
    aspect ratio, crop factor 1: Lensfun's unit radius is half the corner pixels' diagonal)."""
    lensfunpy = pytest.importorskip("lensfunpy")
    W, H = size
    xml = f"""<lensdatabase version="1">
<mount><name>M</name></mount>
<camera><maker>Flat</maker><model>Camera</model><mount>M</mount><cropfactor>1</cropfactor></camera>
<lens><maker>Flat</maker><model>Lens</model><mount>M</mount><cropfactor>1</cropfactor>
<aspect-ratio>{(W - 1) / (H - 1)!r}</aspect-ratio>
<calibration><vignetting model="pa" focal="50" aperture="4" distance="10" k1="{pa[0]}" k2="{pa[1]}" k3="{pa[2]}"/>
</calibration></lens></lensdatabase>"""
    db = lensfunpy.Database(xml=xml, load_common=False, load_bundled=False)
    lens = db.find_lenses(db.find_cameras("Flat", "Camera")[0])[0]
    m = lensfunpy.Modifier(lens, 1.0, W, H)
    m.initialize(
        50.0, 4.0, 10.0, scale=1.0, pixel_format=np.float64, flags=lensfunpy.ModifyFlags.VIGNETTING, reverse=True
    )
    image = np.ones((H, W, 3), np.float64)
    m.apply_color_modification(image)
    return image


def test_fit_recovers_vignetting_from_a_lensfun_vignetted_flat_field():
    """The issue's flat field: a uniform white view (a constant light, nothing else) through a lens
    with natural vignetting, against Lensfun's own pa vignetting of a flat field times the analytic
    cos⁴θ (cos θ = 1/√(1 + x² + y²), x, y the pixel's normalised coordinates); from no optical
    vignetting, k1..k3 come back within 1e-3 (measured ≤ 5.8e-6: the frame is linear in them, and
    lenssim's pa is Lensfun's to 1.8e-6, tests/lens/test_lens_lensfun.py)."""
    from markers import make_scene

    W, H = 160, 120
    camera = {
        "model": "pinhole",
        "resolution": [W, H],
        "fx_px": 150.0,
        "principal_point_px": [(W - 1) / 2, (H - 1) / 2],
        "position": [0.0, 0.0, 0.0],
        "look_at": [0.0, 0.0, 1.0],
    }
    extra = {"lights": [{"type": "constant", "radiance": 1.0}], "lens": {"vignetting": {"natural": True}}}
    flat = make_scene(camera, [], spp=4, extra=extra)
    v, u = np.mgrid[0:H, 0:W]
    x, y = (u - (W - 1) / 2) / 150.0, (v - (H - 1) / 2) / 150.0
    target = _lensfun_flat_field((W, H), PA) * (1.0 / (1.0 + x * x + y * y) ** 2)[..., None]
    params = [f"lens.vignetting.optical.k{i}" for i in (1, 2, 3)]
    result = lenssim.fit(flat, target, params)
    for name, truth in zip(params, PA, strict=True):
        assert abs(result.values[name] - truth) <= 1e-3, (name, result.values[name], truth)
    assert result.rms < 1e-4


def _pose_error(fitted_camera, true_camera) -> tuple[float, float]:
    """(rotation error °, camera-centre error mm) between two cameras."""
    import math

    from lenssim.camera.pose_delta import move_between

    d = move_between(fitted_camera.rotation, fitted_camera.translation, true_camera.rotation, true_camera.translation)
    return math.degrees(float(np.linalg.norm(d[:3]))), 1e3 * float(
        np.linalg.norm(fitted_camera.centre - true_camera.centre)
    )


def test_fit_recovers_the_pose_from_a_start_2_degrees_and_2_cm_off():
    """The camera's pose alone (K and k1 known) from the checkerboard rendered at the true pose
    (another seed), the start turned by 2° and moved by 2.7 cm: within the issue's 0.05° and
    0.5 mm (measured 0.0063°, 0.084 mm). It renders again where the camera is once it has moved
    by a pixel."""
    import math

    from lenssim.frame.grad import scene_at

    truth = _load([*PINHOLE, 'lens.distortion.model="opencv"', "lens.distortion.k1=-0.12"])
    target = lenssim.render(truth.with_overrides(["render.seed=7"]), stages=["lens_warp"]).image
    two = math.radians(2.0)
    move = dict(
        zip([f"camera.pose.{i}" for i in range(6)], (0.6 * two, -0.8 * two, 0.0, 0.02, -0.01, 0.015), strict=True)
    )
    start = scene_at(truth, move)
    assert _pose_error(start.camera, truth.camera)[0] == pytest.approx(2.0)
    result = lenssim.fit(start, target, ["camera.pose"])
    degrees, mm = _pose_error(scene_at(start, result.values).camera, truth.camera)
    assert degrees <= 0.05 and mm <= 0.5, (degrees, mm)


def _corner(size=(320, 240)):
    """Two checkerboards of unlike contrast meeting at 90° (a corner facing the camera): a target
    that fixes the intrinsics and the pose from one view (a single plane does not: its view at
    another cx is, to first order, the view from a turned camera)."""
    from markers import make_scene

    boards = [
        {
            "type": "rectangle",
            "position": [sign * 0.106, 0.0, 0.106],
            "scale": [0.15, 0.15, 1.0],
            "rotation_deg": [0.0, 180.0 + sign * 45.0, 0.0],
            "material": {
                "type": "diffuse",
                "reflectance": {"type": "checkerboard", "color0": dark, "color1": light, "scale": [5.0, 5.0]},
            },
        }
        for sign, dark, light in ((-1.0, 0.05, 0.9), (1.0, 0.1, 0.8))
    ]
    camera = {
        "model": "pinhole",
        "resolution": list(size),
        "fx_px": 410.0,
        "fy_px": 406.25,
        "principal_point_px": [161.15, 118.4],
        "position": [0.05, 0.08, -0.55],
        "look_at": [0.0, 0.0, 0.1],
    }
    lens = {"distortion": {"model": "opencv", "k1": -0.12}}
    return make_scene(camera, boards, spp=64, seed=1, extra={"lights": [{"type": "constant"}], "lens": lens})


def test_fit_recovers_the_intrinsics_k1_and_the_pose_together_on_a_corner():
    """fx, c, k1 and the pose at once, from a start 0.5° and 7 mm off, fx +1 %, cx +2 px, k1 +0.01
    (the corner target, 320×240, 64 spp, the target rendered with another seed). Measured: fx
    +0.0009 %, c +0.019 / +0.033 px, k1 0.42 %, 0.0055°, 0.046 mm (asked fx 0.1 %, c 0.05 px, k1
    1 %, 0.05°, 0.5 mm): c set by the two renders' noise (started at the true values against
    that target cy goes to +0.037 px; against its own render it stays at 0 exactly). Bounds here
    about twice the measured errors. From the issue's full start (fx 5 %, cx 10 px, 2°, 2 cm) the
    image alone does not converge (a checkerboard square is a few of those pixels, and the coarse
    levels find another alignment); with corners it does (``test_fit_corners.py``)."""
    import math

    from lenssim.frame.grad import scene_at

    truth = _corner()
    target = lenssim.render(truth.with_overrides(["render.seed=7"]), stages=["lens_warp"]).image
    half = math.radians(0.5)
    pose_names = [f"camera.pose.{i}" for i in range(6)]
    move = dict(zip(pose_names, (0.6 * half, -0.8 * half, 0.0, 0.005, -0.0025, 0.004), strict=True))
    start = scene_at(
        truth, {**move, "camera.fx_px": 414.1, "camera.principal_point_px.0": 163.15, "lens.distortion.k1": -0.11}
    )
    params = ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1", "camera.pose"]
    result = lenssim.fit(start, target, params)
    check_corner_fit(scene_at(start, result.values), truth, fx_rel=2e-4, c_px=0.1, degrees=0.015, mm=0.15)


def check_corner_fit(fitted, truth, fx_rel: float, c_px: float, degrees: float, mm: float) -> None:
    """The corner target's fitted camera against the truth: fx, c, k1 (1 %) and the pose within bounds."""
    K = fitted.camera.K
    assert K[0, 0] == pytest.approx(410.0, rel=fx_rel)
    assert abs(K[0, 2] - 161.15) <= c_px and abs(K[1, 2] - 118.4) <= c_px, K
    assert fitted.lens.distortion.coeffs[0] == pytest.approx(-0.12, rel=0.01)
    got_degrees, got_mm = _pose_error(fitted.camera, truth.camera)
    assert got_degrees <= degrees and got_mm <= mm, (got_degrees, got_mm)


def test_fit_recovers_the_focus_distance_from_a_defocused_board():
    """The issue's defocused edge: a checkerboard 1.5 m ahead of a 50 mm f/1.4 thin lens focused at
    0.8 m (a 7.4 px blur disk), the target the thin lens's own render (another seed); from a focus
    6 % farther the focus comes back within the issue's 0.5 % (measured +0.23 %, and +0.24 % from
    6 % nearer: the model is the held pinhole render averaged over the aperture, the target
    Mitsuba's aperture samples)."""
    from test_grad import defocused_board

    from lenssim.frame.grad import scene_at

    truth = defocused_board(64)
    target = lenssim.render(truth.with_overrides(["render.seed=7"]), stages=["lens_warp"]).image
    result = lenssim.fit(scene_at(truth, {"camera.focus_distance_m": 0.85}), target, ["camera.focus_distance_m"])
    assert result.values["camera.focus_distance_m"] == pytest.approx(0.8, rel=5e-3)


def test_an_l1_fit_ignores_what_the_scene_does_not_show():
    """A target with what the scene has not: a white 80×60 px sticker over the board's corner. The
    l1 fit (iteratively reweighted) gives the camera back within the issue's bounds (measured fx
    −0.008 %, c −0.005 / +0.002 px, k1 −0.15 %); the l2 fit is pulled off by the sticker (k1
    +9.3 %, fx +0.023 %, cy +0.009 px)."""
    truth = [*PINHOLE, 'lens.distortion.model="opencv"', "lens.distortion.k1=-0.12"]
    target = lenssim.render(_load([*truth, "render.seed=7"]), stages=["lens_warp"]).image.copy()
    target[30:90, 40:120] = 1.0
    start = _load(
        [*truth, "camera.fx_px=430.5", "lens.distortion.k1=-0.07", "camera.principal_point_px=[171.15, 118.4]"]
    )
    params = ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1"]
    v = lenssim.fit(start, target, params, loss="l1").values
    assert v["camera.fx_px"] == pytest.approx(410.0, rel=1e-3)
    assert (
        abs(v["camera.principal_point_px.0"] - 161.15) <= 0.05 and abs(v["camera.principal_point_px.1"] - 118.4) <= 0.05
    )
    assert v["lens.distortion.k1"] == pytest.approx(-0.12, rel=0.01)
    pulled = lenssim.fit(start, target, params, loss="l2").values
    assert abs(pulled["lens.distortion.k1"] / -0.12 - 1.0) > 0.03


def test_fit_refuses_a_loss_it_has_not():
    with pytest.raises(ValueError, match="l2, l1, ssim"):
        lenssim.fit(_load(PINHOLE), np.zeros((240, 320, 3)), ["camera.fx_px"], loss="psnr")
