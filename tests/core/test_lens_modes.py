"""The two lens modes — warp (render ideal, resample) and rays (distort the sensor's rays) —
give the same geometry (within 0.02 px, docs/performance.md) and the same vignetting."""

import numpy as np
import pytest
from markers import blob_moments, disk_objects, grid_pixels

from lenssim import scene as scene_mod
from lenssim.frame.pipeline import render_frame
from lenssim.rendering.renderer import Renderer

W, H = 320, 240
CAM = {
    "model": "pinhole",
    "resolution": [W, H],
    "fx_px": 260.0,
    "fy_px": 255.0,
    "principal_point_px": [162.2, 118.7],
    "f_number": 2.0,
    "position": [0, 0, 0],
    "look_at": [0, 0, 1],
}
LENS = {
    "distortion": {"model": "opencv", "k1": -0.25, "k2": 0.07, "p1": 0.001},
    "chromatic": {"model": "tca_poly3", "vr": 1.0015, "vb": 0.9985},
    "vignetting": {"natural": True},
}


def scene_with(objects, mode, spp):
    raw = {"render": {"spp": spp, "max_depth": 2}, "camera": CAM, "objects": objects, "lens": {**LENS, "mode": mode}}
    return scene_mod.from_dict(raw, source="<test>")


def test_warp_and_rays_agree_on_geometry():
    probe = scene_with([{"type": "sphere", "radius": 0.01}], "warp", 4).camera
    pixels = grid_pixels(W, H, 5, 4, 30)
    depth = 2.0
    world = (np.c_[pixels, np.ones(len(pixels))] @ np.linalg.inv(probe.K).T) * depth
    objects = disk_objects(world, np.full(len(world), 7.0 * depth / probe.fx), probe.rotation)
    warp_scene = scene_with(objects, "warp", 1024)
    renderer = Renderer(warp_scene)
    warped = render_frame(warp_scene, renderer)
    rays = render_frame(scene_with(objects, "rays", 256), renderer)
    assert rays.truth["lens"]["mode"] == "rays"
    import lenssim

    diffs = []
    for ch in range(3):
        predicted = lenssim.project(world, warped.truth, channel=ch)
        for p in predicted:
            cw, _, tw = blob_moments(warped.image[..., ch], p, 12)
            cr, _, tr = blob_moments(rays.image[..., ch], p, 12)
            assert tw > 0 and tr > 0
            diffs.append(np.linalg.norm(cw - cr))
            assert tr == pytest.approx(tw, rel=0.02)  # same flux (vignetting, solid angle)
    diffs = np.array(diffs)
    print(f"warp vs rays: centroid difference mean {diffs.mean():.4f} px, max {diffs.max():.4f} px")
    assert diffs.max() <= 0.02, diffs


def test_rays_mode_vignetting_on_a_uniform_sky():
    raw = {
        "render": {"spp": 16},
        "camera": CAM,
        "lights": [{"type": "constant", "radiance": 1.0}],
        "lens": {"mode": "rays", "vignetting": {"natural": True}},
    }
    scene = scene_mod.from_dict(raw, source="<test>")
    img = render_frame(scene).image[..., 1]
    v, u = np.mgrid[0:H, 0:W]
    x = (u - 162.2) / 260.0
    y = (v - 118.7) / 255.0
    cos4 = (1.0 / (1.0 + x * x + y * y)) ** 2
    np.testing.assert_allclose(img, cos4, rtol=2e-3)  # pixel-area average vs centre value, MC noise
