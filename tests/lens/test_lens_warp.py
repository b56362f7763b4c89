"""The warp: geometry vs the float64 model, per-channel TCA shifts, flux, vignetting, edges, overscan."""

import math

import numpy as np
import pytest

from lenssim.base.errors import ConfigError
from lenssim.lens import distortion as D
from lenssim.lens import warp
from lenssim.lens.config import lens_from_dict

K = np.array([[1000.0, 0.0, 639.3], [0.0, 1002.0, 479.7], [0.0, 0.0, 1.0]])
SIZE = (640, 480)  # small frame, same field as 1280×960 at half the focal length
K = K * np.array([[0.5], [0.5], [1.0]])

LENSES = {
    "barrel": {
        "distortion": {
            "model": "opencv",
            "k1": -0.3,
            "k2": 0.08,
            "p1": 0.0012,
            "p2": -0.0007,
            "k3": -0.01,
            "s1": 0.001,
            "s3": -0.0008,
        }
    },
    "pincushion": {"distortion": {"model": "opencv", "k1": 0.3, "k2": 0.05, "k4": 0.02}},
    "fisheye": {"distortion": {"model": "fisheye", "k1": -0.02, "k2": 0.003, "k3": 0.0, "k4": 0.0, "field_deg": 120}},
    "poly3": {"distortion": {"model": "poly3", "k1": -0.04}},
    "ptlens": {"distortion": {"model": "ptlens", "a": 0.01, "b": -0.04, "c": 0.01}},
    "tca": {
        "distortion": {"model": "opencv", "k1": -0.2},
        "chromatic": {
            "model": "tca_poly3",
            "vr": 1.0015,
            "cr": 0.0004,
            "br": -0.0002,
            "vb": 0.9985,
            "cb": -0.0003,
            "bb": 0.0001,
        },
    },
}


def out_pixels(size):
    uu, vv = np.meshgrid(np.arange(size[0]), np.arange(size[1]))
    return np.stack([uu.ravel(), vv.ravel()], -1).astype(np.float64)


def ideal_grid(Ki, size_i):
    ui, vi = np.meshgrid(np.arange(size_i[0]), np.arange(size_i[1]))
    y = (vi - Ki[1, 2]) / Ki[1, 1]
    x = (ui - Ki[0, 2] - Ki[0, 1] * y) / Ki[0, 0]
    return x, y


@pytest.mark.parametrize("name", list(LENSES))
def test_kernel_positions_match_float64_model(name):
    """The float32 Dr.Jit inverse (what the warp samples at) vs the float64 reference."""
    from drjit.llvm import Float

    lens = lens_from_dict(LENSES[name])
    Ki, size_i = warp.overscan(K, SIZE, lens)
    px = out_pixels(SIZE)[::7]
    xp = warp.dr_math("llvm")
    for ch in range(3):
        ref = warp.source_normalized(px, K, SIZE, lens, ch)
        x, y, z = warp.source_rays_dr(Float(px[:, 0]), Float(px[:, 1]), K, SIZE, lens, ch, xp)
        x, y, z = (np.asarray(a, dtype=np.float64) if not isinstance(a, float) else a for a in (x, y, z))
        got = np.stack([x / z, y / z], -1)
        err_px = np.abs(got - ref).max() * Ki[0, 0]  # in ideal pixels
        assert err_px < 2e-3, (ch, err_px)
        # every source lies inside the ideal image with the margin
        q = np.stack([Ki[0, 0] * ref[:, 0] + Ki[0, 1] * ref[:, 1] + Ki[0, 2], Ki[1, 1] * ref[:, 1] + Ki[1, 2]], -1)
        assert q.min() >= warp.MARGIN_PX and (q[:, 0].max() <= size_i[0] - 1 - warp.MARGIN_PX)
        assert q[:, 1].max() <= size_i[1] - 1 - warp.MARGIN_PX


@pytest.mark.parametrize("name", ["barrel", "fisheye", "ptlens", "tca"])
def test_warp_of_a_smooth_analytic_image(name):
    lens = lens_from_dict(LENSES[name])
    Ki, size_i = warp.overscan(K, SIZE, lens)

    def f(x, y, ch):
        return 0.5 + 0.4 * np.sin(6 * x + 1 + ch) * np.cos(5 * y - ch)

    x, y = ideal_grid(Ki, size_i)
    img = np.stack([f(x, y, c) for c in range(3)], -1).astype(np.float32)
    out = warp.apply_lens(img, Ki, K, SIZE, lens)
    assert out.shape == (SIZE[1], SIZE[0], 3) and out.dtype == np.float32
    px = out_pixels(SIZE)
    for ch in range(3):
        xy = warp.source_normalized(px, K, SIZE, lens, ch)
        ref = f(xy[:, 0], xy[:, 1], ch)
        err = np.abs(out[..., ch].ravel() - ref)
        # |grad f| <= 0.4·(6²+5²)^½ per normalized unit = 3.1e-3 per output px at f = 500 px; the
        # box/bilinear filter's second-order smoothing of this low-frequency pattern is ~1e-5
        assert err.max() < 3e-5, (ch, err.max())


def blob_image(Ki, size_i, centres_normalized, sigma_n):
    x, y = ideal_grid(Ki, size_i)
    img = np.zeros(x.shape)
    for cx, cy in centres_normalized:
        img += np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * sigma_n**2))
    return img


def centroids(chan, guesses, half=8):
    res = []
    for gu, gv in guesses:
        u0, v0 = int(round(gu)), int(round(gv))
        w = chan[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1].astype(np.float64)
        vv, uu = np.mgrid[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1]
        res.append([(w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()])
    return np.array(res)


def test_lateral_ca_per_channel_positions():
    """Blob centroids per channel vs the model's projection, and R−G, B−G shifts, within 0.05 px."""
    lens = lens_from_dict(LENSES["tca"])
    Ki, size_i = warp.overscan(K, SIZE, lens)
    rng = np.random.default_rng(5)
    cen = np.column_stack([rng.uniform(-0.5, 0.5, 12), rng.uniform(-0.38, 0.38, 12)])
    sigma_n = 1.2 / K[0, 0]  # 1.2 output px
    img = blob_image(Ki, size_i, cen, sigma_n)
    out = warp.apply_lens(np.repeat(img[..., None], 3, -1).astype(np.float32), Ki, K, SIZE, lens)
    P = np.column_stack([cen, np.ones(len(cen))])
    proj = [warp.project_points(P, K, SIZE, lens, ch) for ch in range(3)]
    meas = [centroids(out[..., ch], proj[ch]) for ch in range(3)]
    for ch in range(3):
        assert np.abs(meas[ch] - proj[ch]).max() < 0.05, (ch, np.abs(meas[ch] - proj[ch]).max())
    for ch in (0, 2):
        shift_model = proj[ch] - proj[1]
        assert np.abs(shift_model).max() > 0.3  # the effect is real, well above the tolerance
        assert np.abs((meas[ch] - meas[1]) - shift_model).max() < 0.05


def test_project_points_matches_cv2():
    cv2 = pytest.importorskip("cv2")
    lens = lens_from_dict(LENSES["barrel"])
    Kz = K.copy()
    rng = np.random.default_rng(2)
    P = np.column_stack([rng.uniform(-0.6, 0.6, (300, 2)), np.ones(300)]) * rng.uniform(0.5, 9, (300, 1))
    ref, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), Kz, np.array(lens.to_truth()["distortion"]["dist_coeffs"]))
    for ch in range(3):  # no TCA: every channel is the OpenCV projection
        np.testing.assert_allclose(
            warp.project_points(P, Kz, SIZE, lens, ch), ref.reshape(-1, 2), rtol=0, atol=5e-13
        )  # measured 1.1e-13 px
    lens = lens_from_dict(LENSES["fisheye"])
    ref, _ = cv2.fisheye.projectPoints(
        P.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), Kz, np.array(lens.to_truth()["distortion"]["dist_coeffs"])
    )
    np.testing.assert_allclose(warp.project_points(P, Kz, SIZE, lens, 1), ref.reshape(-1, 2), rtol=0, atol=5e-13)


@pytest.mark.parametrize("name", ["barrel", "pincushion", "tca"])
def test_flux_of_a_bright_patch_is_preserved(name):
    """Σ L_out·(solid angle of each output pixel) = Σ L_ideal·(solid angle of each ideal pixel)."""
    lens = lens_from_dict(LENSES[name])
    Ki, size_i = warp.overscan(K, SIZE, lens)
    c = (0.42, -0.27)
    img = blob_image(Ki, size_i, [c], 4.0 / K[0, 0])
    x, y = ideal_grid(Ki, size_i)
    dA_ideal = (1.0 + x**2 + y**2) ** -1.5 / (Ki[0, 0] * Ki[1, 1])  # solid angle per ideal px
    flux_ideal = (img * dA_ideal).sum()
    out = warp.apply_lens(np.repeat(img[..., None], 3, -1).astype(np.float32), Ki, K, SIZE, lens)
    allpx = out_pixels(SIZE)
    for ch in range(3):
        keep = out[..., ch].ravel() > 1e-9 * out[..., ch].max()  # the patch and its tails only
        px = allpx[keep]
        assert 0 < keep.sum() < keep.size // 4
        h = 0.5
        xu = (
            warp.source_normalized(px + [h, 0], K, SIZE, lens, ch)
            - warp.source_normalized(px - [h, 0], K, SIZE, lens, ch)
        ) / (2 * h)
        xv = (
            warp.source_normalized(px + [0, h], K, SIZE, lens, ch)
            - warp.source_normalized(px - [0, h], K, SIZE, lens, ch)
        ) / (2 * h)
        xy = warp.source_normalized(px, K, SIZE, lens, ch)
        dA = np.abs(xu[:, 0] * xv[:, 1] - xu[:, 1] * xv[:, 0]) * (1.0 + (xy**2).sum(1)) ** -1.5
        flux = (out[..., ch].ravel()[keep] * dA).sum()
        assert flux == pytest.approx(flux_ideal, rel=1e-5)  # measured 2.4e-6 (float32 image)
        # negative control: counting pixels (ignoring the mapping's area change) is measurably wrong
    naive = out[..., 1].sum() / (K[0, 0] * K[1, 1]) * (1.0 + c[0] ** 2 + c[1] ** 2) ** -1.5
    assert abs(naive / flux_ideal - 1) > 0.01


def test_vignetting_of_a_white_wall():
    table = dict(LENSES["barrel"])
    table["vignetting"] = {
        "natural": True,
        "optical": {"k1": -0.25, "k2": 0.05, "k3": -0.01},
        "mechanical": {"stop_diameter_mm": 24, "stop_distance_mm": 12},
    }
    lens = lens_from_dict(table)
    Ki, size_i = warp.overscan(K, SIZE, lens)
    a = 0.05 / (2 * 2.8)  # 50 mm f/2.8
    white = np.ones((size_i[1], size_i[0], 3), np.float32)
    out = warp.apply_lens(white, Ki, K, SIZE, lens, aperture_radius=a)
    from lenssim.lens import vignetting as V

    px = out_pixels(SIZE)
    xy = warp.source_normalized(px, K, SIZE, lens, 1)
    r = np.hypot(px[:, 0] - K[0, 2], px[:, 1] - K[1, 2]) / V.pa_radius_px(SIZE)
    pred = (
        V.cos4_from_normalized(xy[:, 0], xy[:, 1])
        * V.pa_factor(r, -0.25, 0.05, -0.01)
        * V.mechanical_factor(np.hypot(xy[:, 0], xy[:, 1]), a, 0.024, 0.012)
    )
    assert pred.min() < 0.6  # strong falloff at the corners: a real test
    rel = np.abs(out[..., 1].ravel() / pred - 1)
    assert rel.max() < 6e-5, rel.max()  # measured 1.7e-5 (float32 Dr.Jit kernel)


def test_edges_do_not_shift():
    """A box-integrated vertical edge: the row sum of the output = edge position + 0.5 exactly."""
    lens = lens_from_dict({"vignetting": {"natural": False}})
    Kp = np.array([[500.0, 0, 320.37], [0, 500.0, 240.81], [0, 0, 1]])
    Ki, size_i = warp.overscan(Kp, SIZE, lens)
    for edge_out in (200.3, 321.77, 400.0):
        e = (edge_out - Kp[0, 2]) * 2 + Ki[0, 2]  # in ideal px
        k = np.arange(size_i[0])
        cov = np.clip(e - (k - 0.5), 0, 1)  # fraction of ideal pixel k left of the edge
        img = np.broadcast_to(cov[None, :, None], (size_i[1], size_i[0], 1)).astype(np.float32)
        out = warp.apply_lens(np.ascontiguousarray(img), Ki, Kp, SIZE, lens)
        est = out[240, :, 0].sum() - 0.5
        assert est == pytest.approx(edge_out, abs=5e-5)  # measured <= 1.1e-5 px


def test_overscan_limits():
    with pytest.raises(ConfigError, match="lens.distortion.*rays"):  # a 180° fisheye cannot be a pinhole image
        lens = lens_from_dict({"distortion": {"model": "fisheye", "field_deg": 180}})
        f = math.hypot(320, 240) / (math.pi / 2)
        warp.overscan(np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]]), SIZE, lens, source="s.toml")
    with pytest.raises(ConfigError, match="absurd|ideal render of .*limit"):
        # a 150° fisheye (corners at 75°): the pinhole ideal image would be ~8× the pixels
        lens = lens_from_dict({"distortion": {"model": "fisheye", "field_deg": 150}})
        f = math.hypot(320, 240) / math.radians(75)
        warp.overscan(np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1]]), SIZE, lens)
    lens = lens_from_dict({})
    Ki, size_i = warp.overscan(K, SIZE, lens)
    assert size_i[0] <= 2 * SIZE[0] + 10 and size_i[1] <= 2 * SIZE[1] + 10


@pytest.mark.parametrize("name", ["barrel", "fisheye", "poly3", "tca"])
def test_ray_mode_kernel_in_float64_matches_truth(name):
    """source_rays_dr (the ray-space sensor's inverse) run on numpy float64: same rays as the truth."""
    lens = lens_from_dict(LENSES[name])
    px = out_pixels(SIZE)[::13]
    for ch in range(3):
        x, y, z = warp.source_rays_dr(px[:, 0], px[:, 1], K, SIZE, lens, ch, D.NP)
        ray = np.stack(np.broadcast_arrays(x, y, z), -1)
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
        ref = warp.unproject_pixels(px, K, SIZE, lens, ch)
        back = warp.project_points(ray, K, SIZE, lens, ch)
        assert np.abs(back - px).max() < 1e-12, np.abs(back - px).max()  # measured 2.3e-13 px
        assert np.abs(ray - ref).max() < 3e-15  # measured 5.6e-16
