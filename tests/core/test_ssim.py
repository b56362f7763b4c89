"""The SSIM loss (``loss="ssim"``: 1 − the mean SSIM, :mod:`lenssim.frame.ssim`) against
scikit-image's own SSIM, its exact derivatives against central differences, and ``lenssim.fit``
with it on a target of another brightness and contrast.

- The mean SSIM equals ``skimage.metrics.structural_similarity(gaussian_weights=True, sigma=1.5,
  use_sample_covariance=False)``: measured 1e-16.
- The gradient and the map's change equal central differences: measured 2e-9 relative.
- ``lenssim.grad``'s SSIM gradient equals the central difference of 1 − SSIM of the frame with the
  ideal render held (float64), for the intrinsics and the OpenCV coefficients: measured ≤ 1.5e-4
  relative (the frame's float32 against float64).
- Recovery with ``loss="ssim"`` from the issue's start (fx +5 %, cx +10 px, k1 +0.05) on 0.6·target
  + 0.1 (another exposure and black level): measured fx +0.029 %, c −0.008 / −0.016 px, k1 4.1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_grad import PARAMS, _held_ideal, _image_with, _moved, scene, smooth_board

import lenssim
from lenssim.frame import ssim

skimage_metrics = pytest.importorskip("skimage.metrics")


def _pair(shape, seed=0):
    rng = np.random.default_rng(seed)
    target = rng.random(shape)
    return target + 0.1 * rng.standard_normal(shape), target


def _skimage(frame, target) -> float:
    channels = {"channel_axis": 2} if frame.ndim == 3 else {}
    return skimage_metrics.structural_similarity(
        frame,
        target,
        gaussian_weights=True,
        sigma=1.5,
        use_sample_covariance=False,
        data_range=float(target.max() - target.min()),
        **channels,
    )


@pytest.mark.parametrize("shape", [(40, 50, 3), (31, 24)])
def test_the_mean_ssim_is_scikit_images(shape):
    frame, target = _pair(shape)
    assert ssim.ssim_map(frame, target).mean == pytest.approx(_skimage(frame, target), abs=1e-12)


def test_the_derivatives_equal_central_differences():
    frame, target = _pair((40, 50, 3), seed=1)
    m = ssim.ssim_map(frame, target)
    direction = np.random.default_rng(2).standard_normal(frame.shape)
    h, L = 1e-6, float(target.max() - target.min())
    up, down = ssim.ssim_map(frame + h * direction, target, L), ssim.ssim_map(frame - h * direction, target, L)
    assert float((ssim.ssim_gradient(m, frame) * direction).sum()) == pytest.approx(
        (up.mean - down.mean) / (2 * h), rel=1e-6
    )
    assert np.allclose(ssim.ssim_change(m, frame, direction), (up.value - down.value) / (2 * h), atol=1e-7)


def test_too_small_an_image_is_refused():
    with pytest.raises(ValueError, match="needs more than 10 px"):
        ssim.ssim_map(np.zeros((10, 40)), np.zeros((10, 40)))


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    return smooth_board(tmp_path_factory.mktemp("ssim"))


def test_grads_ssim_gradient_equals_central_differences(board):
    s = scene(board)
    target = lenssim.grad(_moved(s, "camera.fx_px", 1.5), ["camera.fx_px"], np.zeros((60, 80, 3))).image
    result = lenssim.grad(s, PARAMS, target, loss="ssim")
    assert result.loss == pytest.approx(1.0 - _skimage(result.image.astype(np.float64), target), abs=1e-6)
    held = _held_ideal(s)
    for name, value in result.gradient.items():
        h = 1e-6 if name.startswith("camera") else 1e-8

        def loss(d, name=name):
            return 1.0 - ssim.ssim_map(_image_with(held, s, {name: d}), target).mean

        assert value == pytest.approx((loss(h) - loss(-h)) / (2 * h), rel=1e-3), name


def test_fit_with_ssim_recovers_the_camera_under_another_exposure():
    from test_fit import PINHOLE, _load

    truth = [*PINHOLE, 'lens.distortion.model="opencv"', "lens.distortion.k1=-0.12"]
    target = lenssim.render(_load([*truth, "render.seed=7"]), stages=["lens_warp"]).image
    start = _load(
        [*truth, "camera.fx_px=430.5", "lens.distortion.k1=-0.07", "camera.principal_point_px=[171.15, 118.4]"]
    )
    params = ["camera.fx_px", "camera.principal_point_px", "lens.distortion.k1"]
    v = lenssim.fit(start, 0.6 * target + 0.1, params, loss="ssim").values
    assert v["camera.fx_px"] == pytest.approx(410.0, rel=1e-3)
    assert (
        abs(v["camera.principal_point_px.0"] - 161.15) <= 0.05 and abs(v["camera.principal_point_px.1"] - 118.4) <= 0.05
    )
    assert v["lens.distortion.k1"] == pytest.approx(-0.12, rel=0.1)
