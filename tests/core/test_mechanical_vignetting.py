"""Mechanical vignetting, exact: the thin lens's rays are clipped by a stop in front of the lens.

A uniformly emitting wall on the focus plane: each pixel records the fraction of the aperture
whose rays pass the stop, which must equal the circle–circle overlap of the aperture with the
stop's projection (lenssim.lens.vignetting.mechanical_factor; the same geometry, derived
independently in closed form). Off axis an out-of-focus point becomes a cat's eye.
"""

import math

import numpy as np
from markers import blob_moments, disk_objects

from lenssim import scene as scene_mod
from lenssim.frame.pipeline import render_frame
from lenssim.lens.vignetting import mechanical_factor

W, H = 160, 120
F, N, ZF = 0.05, 1.4, 2.0
STOP_D, STOP_Z = 0.040, 0.05  # m (larger than the 35.7 mm aperture: only off-axis bundles are clipped)


def camera(extra=None):
    return {
        "model": "thinlens",
        "resolution": [W, H],
        "focal_length_mm": F * 1e3,
        "pixel_pitch_um": 150.0,
        "f_number": N,
        "focus_distance_m": ZF,
        "position": [0, 0, 0],
        "look_at": [0, 0, 1],
        **(extra or {}),
    }


LENS = {"vignetting": {"mechanical": {"stop_diameter_mm": STOP_D * 1e3, "stop_distance_mm": STOP_Z * 1e3}}}


def test_stop_clips_rays_as_the_overlap_formula_predicts():
    wall = [
        {
            "type": "rectangle",
            "position": [0, 0, ZF],
            "rotation_deg": [0, 180, 0],
            "scale": 5.0,
            "material": {"type": "diffuse", "reflectance": 0.0},
            "emitter": {"radiance": 1.0},
        }
    ]
    scene = scene_mod.from_dict(
        {"render": {"spp": 1024, "max_depth": 1}, "camera": camera(), "objects": wall, "lens": LENS}, source="<t>"
    )
    result = render_frame(scene)
    img = result.image[..., 1].astype(np.float64)
    cam = scene.camera
    v, u = np.mgrid[0:H, 0:W]
    tan_theta = np.hypot((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy)
    predicted = mechanical_factor(tan_theta, cam.lens_radius_m, STOP_D, STOP_Z, ZF)
    assert predicted.min() < 0.6 and predicted.max() == 1.0  # the stop really vignettes the corners
    blocks = lambda a: a.reshape(H // 8, 8, W // 8, 8).mean(axis=(1, 3))  # noqa: E731
    print(
        f"mechanical vignetting: falloff to {predicted.min():.3f}; 8×8-block |measured − predicted| "
        f"max {np.abs(blocks(img) - blocks(predicted)).max():.4f}"
    )
    np.testing.assert_allclose(blocks(img), blocks(predicted), atol=0.005)
    assert result.truth["lens"]["vignetting"]["mechanical"]["method"].startswith("exact")


def test_off_axis_bokeh_is_a_cats_eye():
    cam = camera()
    probe = scene_mod.from_dict({"camera": cam, "objects": [{"type": "sphere", "radius": 0.01}]}, source="<t>").camera
    z = 0.7
    pts = {"centre": (probe.cx, probe.cy), "corner": (probe.cx + 52.0, probe.cy)}
    world = np.array([[(u - probe.cx) / probe.fx * z, (v - probe.cy) / probe.fy * z, z] for u, v in pts.values()])
    world = (world - probe.translation) @ probe.rotation
    objs = disk_objects(world, [3.0 * z / probe.fx] * 2, probe.rotation, radiance=50.0)
    out = {}
    for name, lens in (("open", None), ("stop", LENS)):
        raw = {"render": {"spp": 1024, "max_depth": 1}, "camera": cam, "objects": objs}
        if lens:
            raw["lens"] = lens
        img = render_frame(scene_mod.from_dict(raw, source="<t>")).image
        out[name] = [blob_moments(img, probe.project(world[i : i + 1])[0], 18)[1] for i in range(2)]
    # without a stop both blurs are round disks of the same size
    assert math.isclose(out["open"][1][0], out["open"][1][1], rel_tol=0.05)
    # with the stop the centre stays round and the off-axis blur is squeezed radially (x here)
    assert math.isclose(out["stop"][0][0], out["stop"][0][1], rel_tol=0.05)
    assert out["stop"][1][0] < 0.85 * out["stop"][1][1], out
