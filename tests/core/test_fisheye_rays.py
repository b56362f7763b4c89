"""A fisheye lens in ray-space mode images beyond 90° off-axis: markers at 30°–110° from the
optical axis land where lenssim.project (Kannala–Brandt, as cv2.fisheye) puts them."""

import numpy as np
from markers import blob_moments

import lenssim
from lenssim import scene as scene_mod
from lenssim.frame.pipeline import render_frame

W, H = 240, 240


def test_fisheye_rays_mode_beyond_ninety_degrees():
    cam = {
        "model": "pinhole",
        "resolution": [W, H],
        "fx_px": 60.0,
        "fy_px": 60.0,
        "principal_point_px": [119.5, 119.5],
        "position": [0, 0, 0],
        "look_at": [0, 0, 1],
    }
    lens = {"mode": "rays", "distortion": {"model": "fisheye", "k1": 0.02, "k2": -0.005, "field_deg": 240.0}}
    probe = scene_mod.from_dict({"camera": cam, "objects": [{"type": "sphere", "radius": 0.01}]}, source="<t>").camera
    angles = np.radians([30.0, 60.0, 85.0, 100.0, 110.0])
    azimuths = np.radians([10.0, 100.0, 200.0, 290.0, 45.0])
    dist = 3.0
    # camera frame = world frame rotated by R (look_at +z): directions in camera coordinates
    dirs_cam = np.stack([np.sin(angles) * np.cos(azimuths), np.sin(angles) * np.sin(azimuths), np.cos(angles)], 1)
    centres = (dist * dirs_cam - probe.translation) @ probe.rotation
    # disks facing the camera centre: radius chosen for ~2.5 px images near the axis
    objects = []
    for c, d in zip(centres, dirs_cam, strict=True):
        world_dir = probe.rotation.T @ d
        # rotation taking +z to -world_dir (the disk faces the camera)
        z = -world_dir
        x = np.cross([0.0, 1.0, 0.0], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        rot = np.stack([x, y, z], 1)
        from markers import euler_from_matrix

        objects.append(
            {
                "type": "disk",
                "position": c.tolist(),
                "scale": 0.12,
                "rotation_deg": euler_from_matrix(rot).tolist(),
                "material": {"type": "diffuse", "reflectance": 0.0},
                "emitter": {"radiance": 1.0},
            }
        )
    scene = scene_mod.from_dict(
        {"render": {"spp": 64, "max_depth": 2}, "camera": cam, "objects": objects, "lens": lens}, source="<t>"
    )
    result = render_frame(scene)
    predicted = lenssim.project(centres, result.truth)
    assert np.linalg.norm(predicted[-1] - [119.5, 119.5]) > 60.0 * np.radians(100)  # really past 90°
    for p in predicted:
        c, _, total = blob_moments(result.image, p, 6)
        assert total > 0, p
        # a disk seen obliquely through a fisheye: its centroid is within a few hundredths of
        # a pixel of its centre's projection for these small images
        assert np.linalg.norm(c - p) < 0.1, (p, c)
