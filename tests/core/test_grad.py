"""``lenssim.grad`` (issue 27, its first part): the frame of the lens stage and the gradient of a loss
against a target with respect to the intrinsics and the OpenCV coefficients.

- Its forward image is the frame ``lenssim.render(scene, stages=["lens_warp"])`` makes, bit for bit.
- Each gradient equals the central finite difference of the same loss (the frame recomputed in
  float64 with the parameter moved by ±h, the ideal render held): within 1e-3 relative, measured
  ≤ 8.6e-5 at h = 1e-6 px (K) and 1e-8 (coefficients); the issue asks 2 %. Larger steps cross the
  resampling's kinks (it is piecewise bilinear): the small cx gradient is 2.9 % off at 1e-5 px.
- A target rendered at other parameters gives gradients that point towards them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from markers import make_scene

import lenssim
from lenssim.base.errors import UserError
from lenssim.frame import grad as grad_mod

CAMERA = {
    "model": "pinhole",
    "resolution": [80, 60],
    "fx_px": 70.0,
    "fy_px": 71.0,
    "principal_point_px": [39.3, 29.6],
    "position": [0.0, 0.0, -1.2],
    "look_at": [0.0, 0.0, 0.0],
}


def smooth_board(folder):
    """A plane with a smooth texture (sinusoids, bilinear-filtered): the frame is smooth in its
    parameters, so difference quotients converge (an edge scene's do not, across a kink)."""
    from PIL import Image

    v, u = np.mgrid[0:256, 0:256] / 256.0
    rgb = 0.5 + 0.4 * np.stack([np.sin(2 * np.pi * 2 * u), np.cos(2 * np.pi * 3 * v), np.sin(2 * np.pi * (u + v))], -1)
    path = folder / "smooth.png"
    Image.fromarray((rgb * 255).round().astype(np.uint8)).save(path)
    texture = {"type": "bitmap", "file": str(path), "raw": True}
    return {
        "type": "rectangle",
        "scale": [1.0, 0.8, 1.0],
        "rotation_deg": [0.0, 180.0, 0.0],
        "material": {"type": "diffuse", "reflectance": texture},
    }


LENS = {"distortion": {"model": "opencv", "k1": -0.12, "k2": 0.02, "p1": 0.001, "p2": -0.0005, "k3": 0.0}}
PARAMS = [
    "camera.fx_px",
    "camera.fy_px",
    "camera.principal_point_px",
    "lens.distortion.k1",
    "lens.distortion.k2",
    "lens.distortion.p1",
    "lens.distortion.p2",
    "lens.distortion.k3",
]
#: difference steps (px, 1): in float64 (``warp_ad(double=True)``: float32 rounds a source position
#: by ~1e-5 px), small enough that few source positions cross a kink of the bilinear resampling
STEP = {"camera": 1e-6, "lens": 1e-8}


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return smooth_board(tmp_path_factory.mktemp("grad"))


FISHEYE = {"distortion": {"model": "fisheye", "k1": 0.04, "k2": -0.01, "k3": 0.002, "k4": 0.0}}
FISHEYE_PARAMS = ["camera.fx_px", "camera.principal_point_px", *(f"lens.distortion.k{i}" for i in range(1, 5))]


def scene(board, lens=LENS, **camera):
    extra = {"lens": lens, "lights": [{"type": "constant", "radiance": 1.0}]}
    return make_scene({**CAMERA, **camera}, [board], spp=4, seed=3, extra=extra)


def test_the_forward_image_is_the_lens_stages_frame(board):
    s = scene(board)
    target = np.zeros((60, 80, 3))
    result = lenssim.grad(s, ["camera.fx_px"], target)
    frame = lenssim.render(s, stages=["lens_warp"])
    assert np.array_equal(result.image, frame.image)
    assert result.loss == pytest.approx(float(np.mean(frame.image.astype(np.float64) ** 2)), rel=1e-5)


def _moved(s, name: str, delta: float):
    """The scene with one parameter moved (the principal point's components by index)."""
    raw = json.loads(json.dumps(s.raw))
    if name.startswith("camera.principal_point_px."):
        raw["camera"]["principal_point_px"][int(name[-1])] += delta
    elif name.startswith("camera."):
        raw["camera"][name.split(".")[1]] += delta
    elif name.startswith("lens.vignetting.optical."):
        optical = raw["lens"].setdefault("vignetting", {}).setdefault("optical", {})
        optical[name[-2:]] = optical.get(name[-2:], 0.0) + delta
    else:
        raw["lens"]["distortion"][name.split(".")[-1]] = raw["lens"]["distortion"].get(name.split(".")[-1], 0.0) + delta
    return lenssim.scene.from_dict(raw, source="<moved>")


def test_gradients_equal_central_differences(board):
    """Each parameter's ∂loss against the central difference of the loss with the ideal render held;
    the target: the frame at other intrinsics and coefficients."""
    s = scene(board)
    target = lenssim.grad(
        _moved(_moved(s, "camera.fx_px", 1.5), "lens.distortion.k1", 0.03), ["camera.fx_px"], np.zeros((60, 80, 3))
    ).image
    result = lenssim.grad(s, PARAMS, target)
    assert set(result.gradient) == set(grad_mod.parameter_names(PARAMS))
    ideal = _held_ideal(s)
    for name, value in result.gradient.items():
        h = STEP[name.split(".")[0]]
        up = _loss_with(ideal, s, {name: +h}, target)
        down = _loss_with(ideal, s, {name: -h}, target)
        fd = (up - down) / (2 * h)
        assert value == pytest.approx(fd, rel=1e-3), (name, value, fd)


def _held_ideal(s):
    """The ideal render and the warp stage the gradient was taken on."""
    from lenssim.base.stage import FrameContext, RenderRequest
    from lenssim.frame.pipeline import render_request
    from lenssim.rendering.renderer import Renderer

    stage = grad_mod.warp_stage(s)
    renderer = Renderer(s)
    request = RenderRequest(camera=s.camera, spp=s.render.spp, seed=s.render.seed)
    stage.plan(request, FrameContext(scene=s, renderer=renderer, camera=s.camera, request=request, seed=s.render.seed))
    image, _ = render_request(renderer, s, request)
    return np.asarray(image, np.float32), stage


def _loss_with(held, s, moves: dict, target, double=True) -> float:
    return float(np.mean((_image_with(held, s, moves, double) - target) ** 2))


def _image_with(held, s, moves: dict, double=True) -> np.ndarray:
    """The frame (60, 80, 3) float64 of the held ideal render with the parameters ``moves`` moved."""
    from lenssim.lens import warp_ad

    ideal, stage = held
    values = grad_mod._values(s, stage)
    for name, delta in moves.items():
        values[name] += delta
    xp = warp_ad.ad_math()
    model = grad_mod.model_of(s)
    vignetting = {"natural": stage.lens.natural, "optical": any(n.startswith("lens.vignetting") for n in values)}
    out = warp_ad.warp_ad(
        ideal, stage.K_ideal, (80, 60), values, xp, stage.lens.supersample, double, model, **vignetting
    )
    return np.stack([np.asarray(c, np.float64) for c in out], -1).reshape(60, 80, 3)


def test_fisheye_gradients_equal_central_differences(board):
    """The OpenCV fisheye (θ_d = θ(1 + k1θ² + … + k4θ⁸)): its frame is the lens stage's and every
    gradient the float64 central difference's (measured ≤ 5.6e-5 relative)."""
    s = scene(board, lens=FISHEYE)
    moved = _moved(_moved(s, "camera.fx_px", 1.0), "lens.distortion.k1", 0.02)
    target = lenssim.grad(moved, ["camera.fx_px"], np.zeros((60, 80, 3))).image
    result = lenssim.grad(s, FISHEYE_PARAMS, target)
    assert np.array_equal(
        lenssim.grad(s, ["camera.fx_px"], target).image, lenssim.render(s, stages=["lens_warp"]).image
    )
    held = _held_ideal(s)
    for name, value in result.gradient.items():
        h = STEP[name.split(".")[0]]
        fd = (_loss_with(held, s, {name: h}, target) - _loss_with(held, s, {name: -h}, target)) / (2 * h)
        assert value == pytest.approx(fd, rel=1e-3), (name, value, fd)
    with pytest.raises(ValueError, match="not differentiable"):
        lenssim.grad(s, ["lens.distortion.p1"], target)  # an OpenCV coefficient the fisheye has not


def test_the_gradient_points_to_the_targets_parameters(board):
    """A target rendered at fx + 2 px and k1 + 0.02: descending the gradient lowers the loss."""
    s = scene(board)
    target = lenssim.grad(
        _moved(_moved(s, "camera.fx_px", 2.0), "lens.distortion.k1", 0.02), ["camera.fx_px"], np.zeros((60, 80, 3))
    ).image
    result = lenssim.grad(s, ["camera.fx_px", "lens.distortion.k1"], target)
    assert result.gradient["camera.fx_px"] < 0 and result.gradient["lens.distortion.k1"] < 0  # both must grow


def test_a_scene_without_distortion_is_differentiated_as_a_zero_opencv_model(board):
    s = make_scene(CAMERA, [board], spp=4, extra={"lights": [{"type": "constant"}]})
    result = lenssim.grad(s, ["lens.distortion.k1", "camera.fx_px"], np.zeros((60, 80, 3)))
    assert np.isfinite(list(result.gradient.values())).all() and result.gradient["lens.distortion.k1"] != 0.0


@pytest.mark.parametrize(
    "params, target_shape, words",
    [
        (["camera.focal_length_mm"], (60, 80, 3), "not differentiable here"),
        (["camera.fx_px"], (30, 80, 3), "the target is 80x30"),
        (["camera.fx_px"], (60, 80, 2), "channel"),
    ],
)
def test_bad_requests_say_what_is_allowed(board, params, target_shape, words):
    with pytest.raises(ValueError, match=words):
        lenssim.grad(scene(board), params, np.zeros(target_shape))


VIGNETTED = {**LENS, "vignetting": {"natural": True, "optical": {"k1": -0.3, "k2": 0.05, "k3": -0.01}}}
VIGNETTING = [f"lens.vignetting.optical.k{i}" for i in (1, 2, 3)]


@pytest.mark.parametrize(
    "lens", [VIGNETTED, {**FISHEYE, "vignetting": VIGNETTED["vignetting"]}], ids=["opencv", "fisheye"]
)
def test_vignetting_is_in_the_frame_and_its_gradient(board, lens):
    """Natural (cos⁴ of the chief ray the intrinsics and coefficients give) and Lensfun pa vignetting
    (about (cx, cy), its k1..k3 variables): the frame is the lens stage's, bit for bit, and every
    gradient the float64 central difference's, fx and c through both factors too."""
    s = scene(board, lens=lens)
    moved = _moved(_moved(s, "lens.vignetting.optical.k1", 0.1), "camera.fx_px", 1.0)
    moved = _moved(moved, "camera.principal_point_px.1", 0.5)  # every gradient well away from 0
    target = lenssim.grad(moved, ["camera.fx_px"], np.zeros((60, 80, 3))).image
    params = ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1", *VIGNETTING]
    result = lenssim.grad(s, params, target)
    assert np.array_equal(result.image, lenssim.render(s, stages=["lens_warp"]).image)
    held = _held_ideal(s)
    for name, value in result.gradient.items():
        h = STEP[name.split(".")[0]]
        fd = (_loss_with(held, s, {name: h}, target) - _loss_with(held, s, {name: -h}, target)) / (2 * h)
        assert value == pytest.approx(fd, rel=1e-3), (name, value, fd)


def test_pa_coefficients_are_variables_on_a_lens_without_vignetting(board):
    """A scene without optical vignetting starts its pa at 0 (a factor of 1: the frame unchanged)."""
    s = scene(board)
    result = lenssim.grad(s, VIGNETTING, np.zeros((60, 80, 3)))
    assert np.array_equal(result.image, lenssim.render(s, stages=["lens_warp"]).image)
    assert all(g > 0 for g in result.gradient.values())  # darkening the corners lowers a loss against black


def test_effects_it_does_not_differentiate_are_refused(board):
    s = scene(board).with_overrides(['lens.chromatic.model="tca_poly3"', "lens.chromatic.vr=1.001"])
    with pytest.raises(UserError, match="no chromatic aberration"):
        lenssim.grad(s, ["camera.fx_px"], np.zeros((60, 80, 3)))


def test_a_held_render_serves_many_evaluations(board):
    """prepare() renders once; loss_and_gradient() at the scene's values is grad()'s result, and at
    moved values it is the moved scene's frame (the same held render)."""
    s = scene(board)
    target = np.full((60, 80, 3), 0.5)
    prepared = grad_mod.prepare(s)
    value, gradient, _ = grad_mod.loss_and_gradient(prepared, prepared.values, ["camera.fx_px"], target)
    direct = lenssim.grad(s, ["camera.fx_px"], target)
    assert value == pytest.approx(direct.loss, rel=1e-6) and gradient == pytest.approx(direct.gradient, rel=1e-6)
    moved = dict(prepared.values, **{"camera.fx_px": prepared.values["camera.fx_px"] + 0.5})
    _, _, channels = grad_mod.loss_and_gradient(prepared, moved, ["camera.fx_px"], target)
    assert not np.array_equal(grad_mod.image_of(prepared, channels), direct.image)


#: A move of the camera in all six directions (rad, m): every component of the gradient well away from 0.
POSE_MOVE = dict(zip(grad_mod.warp_ad.POSE, (0.01, 0.02, 0.03, 0.01, -0.01, 0.03), strict=True))


def _prepared_loss(prepared, s, moves: dict, target) -> float:
    """The loss of the frame of ``prepared`` (its held render and surface) with ``moves`` added to
    its values, in float64."""
    from lenssim.lens import warp_ad

    values = dict(prepared.values)
    for name, delta in moves.items():
        values[name] += delta
    stage = prepared.stage
    out = warp_ad.warp_ad(
        prepared.ideal,
        stage.K_ideal,
        prepared.size,
        values,
        warp_ad.ad_math(),
        stage.lens.supersample,
        True,
        prepared.model,
        held_surface=prepared.held_surface,
    )
    W, H = prepared.size
    image = np.stack([np.asarray(c, np.float64) for c in out], -1).reshape(H, W, -1)
    return float(np.mean((image - target) ** 2))


def test_pose_gradients_equal_central_differences_of_the_held_frame(board):
    """The pose's move δ = (ω, v) with K and k1: the frame at δ = 0 is the lens stage's bit for bit,
    and each gradient the float64 central difference of the same frame (held render and surface) at
    ±1e-8 (measured ≤ 6.7e-6 relative; at 1e-7 the steps cross the resampling's kinks, 1.3e-3)."""
    s = scene(board)
    target = lenssim.grad(grad_mod.scene_at(s, POSE_MOVE), ["camera.fx_px"], np.zeros((60, 80, 3))).image
    result = lenssim.grad(s, ["camera.pose", "camera.fx_px", "lens.distortion.k1"], target)
    assert np.array_equal(result.image, lenssim.render(s, stages=["lens_warp"]).image)
    assert set(result.gradient) == {*grad_mod.warp_ad.POSE, "camera.fx_px", "lens.distortion.k1"}
    prepared = grad_mod.prepare(s, pose=True)
    for name, value in result.gradient.items():
        h = 1e-8
        fd = (_prepared_loss(prepared, s, {name: h}, target) - _prepared_loss(prepared, s, {name: -h}, target)) / (
            2 * h
        )
        assert value == pytest.approx(fd, rel=1e-4), (name, value, fd)


def _rendered_loss(s, moves: dict, loss) -> float:
    return loss(lenssim.render(grad_mod.scene_at(s, moves), stages=["lens_warp"]).image.astype(np.float64))


def test_pose_gradient_is_the_derivative_of_the_rendered_frame_on_a_smooth_scene(board):
    """Against the scene rendered again at δ = ±h (h = 1e-3 rad / m, a 0.07 px move; the same seed,
    256 spp): the held render's view from the moved camera has the rendered frame's derivative,
    each component within 2 % (measured ≤ 0.60 %; 2.7 % at 64 spp, 0.44 % at 1024: the held
    render's noise)."""
    s = scene(board).with_overrides(["render.spp=256"])
    moved = grad_mod.scene_at(s, POSE_MOVE).with_overrides(["render.seed=11"])
    target = lenssim.render(moved, stages=["lens_warp"]).image.astype(np.float64)
    result = lenssim.grad(s, ["camera.pose"], target)
    h = 1e-3

    def l2(image):
        return float(np.mean((image - target) ** 2))

    for name in grad_mod.warp_ad.POSE:
        fd = (_rendered_loss(s, {name: h}, l2) - _rendered_loss(s, {name: -h}, l2)) / (2 * h)
        assert result.gradient[name] == pytest.approx(fd, rel=0.02), (name, result.gradient[name], fd)


def test_pose_gradient_follows_the_edges_on_a_checkerboard():
    """The edge scene: the checkerboard on its border, the background around it (160×120, 1024 spp),
    a linear loss (a smooth weight image): the gradient against the scene rendered again at ±1e-3
    is within 2 % of the differences' norm (measured 0.56 %). Each pixel follows the nearest
    surface among its 3 × 3 neighbours' (:func:`lenssim.frame.grad.held_surface`), so the board's
    outline moves with the board: following each pixel's own surface instead left the background
    pixels beside it still under a translation, and the error was 4.7 % (20 % in x and z)."""
    from pathlib import Path

    board_file = Path(__file__).resolve().parents[2] / "scenes" / "checkerboard.toml"
    small = [
        "camera.resolution=[160,120]",
        "camera.fx_px=205",
        "camera.fy_px=203",
        "camera.principal_point_px=[80.6,59.2]",
    ]
    s = lenssim.load(board_file, [*small, "render.spp=1024"])
    v, u = np.mgrid[0:120, 0:160] / np.array([120.0, 160.0])[:, None, None]
    weight = np.stack(
        [np.sin(2 * np.pi * (u + 0.3 * v)) + 0.2, np.cos(2 * np.pi * (0.7 * u - v)), np.sin(2 * np.pi * 1.3 * v)], -1
    )

    def linear(channels, goal):
        return sum(dr.mean(c * g) for c, g in zip(channels, goal, strict=True)) / 3

    import drjit as dr

    result = lenssim.grad(s, ["camera.pose"], weight, loss=linear)
    h = 1e-3
    names = grad_mod.warp_ad.POSE
    g = np.array([result.gradient[n] for n in names])
    fd = np.array(
        [
            (
                _rendered_loss(s, {n: h}, lambda im: float(np.mean(im * weight)))
                - _rendered_loss(s, {n: -h}, lambda im: float(np.mean(im * weight)))
            )
            / (2 * h)
            for n in names
        ]
    )
    assert np.linalg.norm(g - fd) <= 0.02 * np.linalg.norm(fd), (g, fd)


def defocused_board(spp: int = 64, **camera):
    """A checkerboard plane 1.5 m ahead of a 50 mm f/1.4 thin lens focused at 0.8 m (a blur disk
    of 7.4 px at 160×120), its K from the focal length and the pitch: fx = z'/pitch breathes."""
    checker = {"type": "checkerboard", "color0": 0.05, "color1": 0.9, "scale": [4.0, 3.0]}
    plane = {
        "type": "rectangle",
        "position": [0.0, 0.0, 1.5],
        "scale": [0.9, 0.7, 1.0],
        "rotation_deg": [0.0, 180.0, 0.0],
        "material": {"type": "diffuse", "reflectance": checker},
    }
    thin = {
        "model": "thinlens",
        "resolution": [160, 120],
        "focal_length_mm": 50.0,
        "sensor_width_mm": 24.0,
        "f_number": 1.4,
        "focus_distance_m": 0.8,
        "position": [0.0, 0.0, 0.0],
        "look_at": [0.0, 0.0, 1.0],
        **camera,
    }
    return make_scene(thin, [plane], spp=spp, seed=1, extra={"lights": [{"type": "constant"}]})


FOCUS = ["camera.focus_distance_m", "camera.f_number"]


def test_the_defocus_model_is_the_thin_lens_render_and_its_gradient_its_own():
    """The held pinhole render averaged over 128 aperture points (:mod:`lenssim.lens.defocus_ad`) is
    the thin lens's own render to its noise (RMS 0.007 at 256 spp on a 0..0.9 board), and its
    gradient the central difference of the same model at ±1e-3 (float32: measured ≤ 0.15 %)."""
    s = defocused_board(256)
    target = lenssim.render(
        grad_mod.scene_at(s, {"camera.focus_distance_m": 0.84}).with_overrides(["render.seed=7"]), stages=["lens_warp"]
    ).image
    result = lenssim.grad(s, FOCUS, target)
    real = lenssim.render(s, stages=["lens_warp"]).image
    assert float(np.sqrt(np.mean((result.image - real) ** 2))) < 0.012
    prepared = grad_mod.prepare(s, focus=True)

    def model_loss(name, delta):
        values = dict(prepared.values, **{name: prepared.values[name] + delta})
        image = grad_mod.image_of(
            prepared, grad_mod.warped(prepared, grad_mod.variables_of(prepared, values, [])), np.float64
        )
        return float(np.mean((image - target) ** 2))

    for name in FOCUS:
        fd = (model_loss(name, 1e-3) - model_loss(name, -1e-3)) / 2e-3
        assert result.gradient[name] == pytest.approx(fd, rel=5e-3), (name, result.gradient[name], fd)


def test_focus_and_f_number_gradients_are_the_rendered_thin_lens_frames_derivative():
    """Against the thin lens rendered again at ±1e-2 (m, f-number; the same seed, 1024 spp): within
    2 % (measured 0.70 % for the focus, whose gradient includes the breathing fx = z'/pitch, and
    0.43 % for N; steps of 1e-3 measure the sample crossings' noise, 1.6 % and 4 %)."""
    s = defocused_board(1024)
    target = lenssim.render(
        grad_mod.scene_at(s, {"camera.focus_distance_m": 0.84, "camera.f_number": 1.5}).with_overrides(
            ["render.seed=7"]
        ),
        stages=["lens_warp"],
    ).image.astype(np.float64)
    result = lenssim.grad(s, FOCUS, target)

    def l2(image):
        return float(np.mean((image - target) ** 2))

    for name, value in (("camera.focus_distance_m", 0.8), ("camera.f_number", 1.4)):
        h = 1e-2
        fd = (_rendered_loss(s, {name: value + h}, l2) - _rendered_loss(s, {name: value - h}, l2)) / (2 * h)
        assert result.gradient[name] == pytest.approx(fd, rel=0.02), (name, result.gradient[name], fd)


@pytest.mark.parametrize(
    "camera, words",
    [
        ({"model": "pinhole", "focus_distance_m": None, "f_number": None}, "need a thin lens"),
        ({"aperture_blades": 6}, "round aperture"),
    ],
    ids=["pinhole", "blades"],
)
def test_focus_gradients_need_a_thin_lens_with_a_round_aperture(camera, words):
    s = defocused_board(4, **{k: v for k, v in camera.items() if v is not None})
    if camera.get("model") == "pinhole":
        raw = json.loads(json.dumps(s.raw))
        for key in ("focus_distance_m", "f_number"):
            raw["camera"].pop(key, None)
        s = lenssim.scene.from_dict(raw, source="<pinhole>")
    with pytest.raises(ValueError, match=words):
        lenssim.grad(s, ["camera.focus_distance_m"], np.zeros((120, 160, 3)))
