"""Lens effects on real renders (lenssim.rendering.renderer): distorted checkerboard corners, axial CA blur."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.camera import frames
from lenssim.lens import chromatic as C
from lenssim.lens import warp
from lenssim.lens.config import lens_from_dict

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_rendered_distorted_checkerboard_corners():
    cv2 = pytest.importorskip("cv2")
    import lenssim
    from lenssim.rendering.renderer import Renderer

    scene = lenssim.load(ROOT / "scenes" / "checkerboard.toml")
    W, H = 1280, 960
    K = np.array([[1640.0, 0, 644.6], [0, 1625.0, 473.6], [0, 0, 1]])
    # camera close enough that the board's outer corners sit ~0.33 (normalized) off-axis
    R = frames.rotation_look_at(np.array([0.03, 0.06, -0.5]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    t = frames.translation_from_position(R, np.array([0.03, 0.06, -0.5]))
    cam = dataclasses.replace(scene.camera, rotation=R, translation=t)
    lens = lens_from_dict(
        {"distortion": {"model": "opencv", "k1": -0.35, "k2": 0.12, "p1": 0.0015, "p2": -0.001, "k3": 0.01}}
    )
    Ki, (Wi, Hi) = warp.overscan(K, (W, H), lens)
    ideal = Renderer(scene).render_radiance(dataclasses.replace(cam, width=Wi, height=Hi, K=Ki), 16, 1)
    out = warp.apply_lens(ideal, Ki, K, (W, H), lens)
    xs, ys = -0.15 + 0.03 * np.arange(1, 10), -0.105 + 0.03 * np.arange(1, 7)
    P = np.array([[x, y, 0.0] for y in ys for x in xs])
    proj = warp.project_points(P @ cam.rotation.T + cam.translation, K, (W, H), lens)
    g = out.mean(-1)
    img8 = np.clip(g / g.max() * 255.0, 0, 255).astype(np.uint8)
    ok, corners = cv2.findChessboardCornersSB(img8, (9, 6), flags=cv2.CALIB_CB_ACCURACY)
    assert ok
    c = corners.reshape(-1, 2).astype(np.float64)
    d = np.linalg.norm(c[:, None] - proj[None], axis=-1)
    err = d.min(1)
    assert len(set(d.argmin(1))) == 54
    print(f"SB corners vs projection: mean {err.mean():.4f} px, max {err.max():.4f} px")
    assert err.mean() <= 0.03 and err.max() <= 0.1
    # the distortion is large where the corners are: ignoring it would be ~px off
    proj0 = warp.project_points(P @ cam.rotation.T + cam.translation, K, (W, H), lens_from_dict({}))
    assert np.abs(proj0 - proj).max() > 5.0


def disk_esf(x, x0, rho, lo, hi):
    d = np.clip((x - x0) / rho, -1, 1)
    frac = 1.0 - (np.arccos(d) - d * np.sqrt(1 - d * d)) / math.pi  # disk area left of x
    return lo + (hi - lo) * frac


def test_axial_ca_blur_matches_dispersion_model():
    pytest.importorskip("scipy")
    from scipy.optimize import least_squares

    from lenssim.rendering.renderer import Renderer
    from lenssim.scene.loader import from_dict

    f_d, N, z_t, pitch = 0.05, 1.4, 1.0, 10e-6
    W, H = 320, 64
    raw = {
        "render": {"spp": 64, "seed": 3},
        "camera": {
            "model": "thinlens",
            "resolution": [W, H],
            "focal_length_mm": f_d * 1e3,
            "pixel_pitch_um": pitch * 1e6,
            "f_number": N,
            "focus_distance_m": z_t,
            "position": [0.0, 0.0, 0.0],
            "look_at": [0.0, 0.0, 1.0],
        },
        "objects": [
            {
                "type": "rectangle",
                "position": [0.5, 0.0, z_t],
                "scale": [0.5, 0.5, 1.0],
                "rotation_deg": [0.0, 180.0, 0.0],
                "material": {"type": "diffuse", "reflectance": 0.9},
            },
            {
                "type": "rectangle",
                "position": [0.0, 0.0, z_t + 0.001],
                "scale": [1.0, 1.0, 1.0],
                "rotation_deg": [0.0, 180.0, 0.0],
                "material": {"type": "diffuse", "reflectance": 0.05},
            },
        ],
        "lights": [{"type": "constant", "radiance": 1.0}],
    }
    scene = from_dict(raw, source="<axial>", base_dir=ROOT)
    lens = lens_from_dict({"chromatic": {"model": "axial", "n_d": 1.5168, "V_d": 64.17}})
    ch = C.axial_channels(f_d, z_t, N, lens.axial.n_d, lens.axial.V_d, lens.axial.wavelengths)
    z_s = ch[0].sensor_distance
    fx = z_s / pitch
    K = np.array([[fx, 0, (W - 1) / 2], [0, fx, (H - 1) / 2], [0, 0, 1.0]])
    r = Renderer(scene)
    x = np.arange(W, dtype=np.float64)
    measured, predicted = [], []
    for c in range(3):
        cam = dataclasses.replace(
            scene.camera, K=K, focus_distance_m=ch[c].focus_distance, aperture_diameter_m=2 * ch[c].aperture_radius
        )
        img = r.render_radiance(cam, 64, 3 + c)[..., c]
        prof = img.mean(0)
        coc_px = float(C.coc_diameter(z_t, ch[c].focal_length, z_s, 2 * ch[c].aperture_radius)) / pitch
        predicted.append(coc_px)
        if coc_px < 1.0:
            # in focus: a sharp, pixel-wide edge
            assert (
                np.count_nonzero((prof > prof.min() + 0.05 * np.ptp(prof)) & (prof < prof.max() - 0.05 * np.ptp(prof)))
                <= 2
            )
            measured.append(0.0)
            continue
        fit = least_squares(
            lambda p, prof=prof: disk_esf(x, *p) - prof, [(W - 1) / 2, coc_px / 2 * 1.2, prof.min(), prof.max()]
        )
        measured.append(2 * fit.x[1])
    print("CoC predicted px", predicted, "measured", measured)
    assert predicted[1] == 0.0  # the focus channel: the same image distance twice
    for c in (0, 2):
        assert predicted[c] > 10
        assert measured[c] == pytest.approx(predicted[c], rel=0.02)
