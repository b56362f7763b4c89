"""The equirectangular (360°) camera: rendered emitters land where lenssim.project says, the
projection and unprojection invert each other, the map is the one the issue writes down, and
the keys and tables it has no use for are refused in one line.

The reference for the rendered image is the map itself (lenssim.camera.equirectangular, checked
here against the issue's formulas): a small emissive sphere is seen as a cap of the direction
sphere, a disk of angular radius ρ = asin(r/D) about the direction of its centre. Its image is
that disk in (longitude, latitude), stretched in u by 1/cos(lat) over the cap, so its centroid
lies ~ρ²·tan(lat)/4 towards the pole from the centre's projection (second order: 0.012 px at
ρ = 1°, lat = 70°, 2 px per degree, computed by integrating the cap); the box filter's sampling
(Sheppard) adds ~0.01 px for blobs a few px wide.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from markers import blob_moments, make_scene
from scene_toml import scene_toml

import lenssim
from lenssim.base.exr import read_exr
from lenssim.camera.equirectangular import check_window, pixels_from_rays, rays_from_pixels
from lenssim.cli import main

W, H = 720, 360  # 2 px per degree
#: A pose that is no axis permutation: the map must follow R, t.
POSE = {"position": [0.3, 1.2, -0.5], "look_at": [1.1, 1.0, 2.4], "up": [0.15, 1.0, 0.05]}
CAMERA = {"model": "equirectangular", "resolution": [W, H], **POSE}
#: (longitude, latitude) in degrees: ahead, the sides, behind the camera (near the ±180° seam on
#: both edges, without straddling it), high latitudes (±70°) and between.
LON_LAT = [
    (0.0, 0.0),
    (90.0, 0.0),
    (-90.0, 0.0),
    (177.0, 5.0),
    (-176.0, -12.0),
    (135.0, -30.0),
    (-120.0, 45.0),
    (45.0, 70.0),
    (-60.0, -70.0),
    (160.0, 68.0),
    (0.0, -45.0),
    (100.0, 60.0),
    (-30.0, 20.0),
    (-150.0, -55.0),
]
CAP_DEG = 1.0  # angular radius of each emitter's cap: 2 px


def camera_directions(lon_lat_deg) -> np.ndarray:
    lon, lat = np.radians(np.asarray(lon_lat_deg, np.float64)).T
    return np.stack([np.cos(lat) * np.sin(lon), -np.sin(lat), np.cos(lat) * np.cos(lon)], -1)


def emitters(centres, radius):
    return [
        {
            "type": "sphere",
            "position": [float(v) for v in c],
            "radius": float(radius),
            "material": {"type": "diffuse", "reflectance": 0.0},
            "emitter": {"radiance": 1.0},
        }
        for c in centres
    ]


def moments(image, guess, half_window):
    """:func:`markers.blob_moments` on the image padded with black, so that a window may reach past
    the left and right edges (a blob near the seam) without leaving the array."""
    pad = int(math.ceil(half_window)) + 1
    padded = np.pad(image, ((pad, pad), (pad, pad), (0, 0)))
    c, var, total = blob_moments(padded, np.asarray(guess) + pad, half_window)
    return c - pad, var, total


def world_points(camera, directions, distance):
    """World points at ``distance`` (m) from the camera centre along camera-frame ``directions``."""
    return (directions * distance - camera.translation) @ camera.rotation


def measured_errors(camera_table, lon_lat, distance=3.0, spp=256):
    probe = make_scene(camera_table, [{"type": "sphere", "radius": 0.01}]).camera
    lon_range, lat_range = probe.sphere_window
    px_per_rad = (probe.width / (lon_range[1] - lon_range[0]), probe.height / (lat_range[1] - lat_range[0]))
    centres = world_points(probe, camera_directions(lon_lat), distance)
    scene = make_scene(camera_table, emitters(centres, distance * math.sin(math.radians(CAP_DEG))), spp=spp)
    result = lenssim.render(scene)
    predicted = lenssim.project(centres, result.truth)
    assert np.isfinite(predicted).all()
    errors = []
    for p, (_, lat) in zip(predicted, lon_lat, strict=True):
        cap_px = math.radians(CAP_DEG) * max(px_per_rad)
        c, _, total = moments(result.image, p, cap_px / math.cos(math.radians(lat)) + 4)
        assert total > 0, f"no emitter near {p}"
        errors.append(np.linalg.norm(c - p))
    return np.array(errors), predicted, result


def test_rendered_emitters_land_on_the_projection():
    """Emitters all around the sphere, behind the camera, beside the seam and at ±70°: their image
    centroids lie on lenssim.project of their centres within 0.05 px (720×360, 256 spp; measured
    mean 0.006 px, max 0.013 px, the largest at high latitude: the cap's second-order stretch)."""
    errors, predicted, result = measured_errors(CAMERA, LON_LAT)
    print(f"equirectangular 360°: centroid error mean {errors.mean():.4f} px, max {errors.max():.4f} px")
    assert errors.max() <= 0.05, errors
    # the truth's own words: no K, no P, the window, the map in words
    cam = result.truth["camera"]
    assert cam["K"] is None and cam["P"] is None and cam["model"] == "equirectangular"
    assert cam["equirectangular"]["longitude_range_deg"] == [-180.0, 180.0]
    assert cam["equirectangular"]["latitude_range_deg"] == [-90.0, 90.0]
    assert "atan2(x, z)" in cam["equirectangular"]["convention"] and cam["fov_deg"] == [360.0, 180.0]
    # the projection is the issue's formula of the centres' longitudes and latitudes
    lon, lat = np.radians(np.asarray(LON_LAT)).T
    expected = np.stack([(lon / (2 * np.pi) + 0.5) * W - 0.5, (0.5 - lat / np.pi) * H - 0.5], -1)
    np.testing.assert_allclose(predicted, expected, atol=1e-9)


def test_a_window_renders_its_part_of_the_sphere():
    """A longitude/latitude window (160° × 60° on 320×120): the emitters inside land on
    lenssim.project within 0.05 px (measured max 0.01 px); one outside the window projects to NaN
    and is not in the image."""
    window = {"longitude_range_deg": [-60.0, 100.0], "latitude_range_deg": [-20.0, 40.0]}
    table = dict(CAMERA, resolution=[320, 120], **window)
    inside = [(0.0, 0.0), (-50.0, 30.0), (90.0, -15.0), (40.0, 35.0), (20.0, -10.0)]
    errors, predicted, result = measured_errors(table, inside, spp=256)
    print(f"equirectangular window: centroid error mean {errors.mean():.4f} px, max {errors.max():.4f} px")
    assert errors.max() <= 0.05, errors
    # +z at u = (0 − lo)/(hi − lo)·W − ½, v = (lat_hi − 0)/(lat_hi − lat_lo)·H − ½
    assert predicted[0] == pytest.approx([60.0 / 160.0 * 320 - 0.5, 40.0 / 60.0 * 120 - 0.5], abs=1e-9)
    camera = result.truth["camera"]
    assert camera["equirectangular"]["longitude_range_deg"] == [-60.0, 100.0]
    outside = world_points(
        make_scene(table, [{"type": "sphere"}]).camera, camera_directions([(120.0, 0.0), (0.0, 50.0)]), 3.0
    )
    assert np.isnan(lenssim.project(outside, result.truth)).all()


def test_project_and_unproject_invert_each_other_over_every_pixel():
    """Every pixel centre of a 720×360 sphere, and of a window, back through the projection to
    1e-12 px (camera frame: the map itself); through the pose and world points to 1e-8 px (a
    pixel beside the pole is cos(89.75°) = 0.004 of a ray away from the axis, so the pose's
    rounding grows by 1/cos(lat) in longitude there)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    pixels = np.stack([u.ravel(), v.ravel()], -1)
    for lon, lat in [((-math.pi, math.pi), (-math.pi / 2, math.pi / 2)), ((-1.0, 1.7), (-0.3, 0.9))]:
        rays = rays_from_pixels(pixels, (W, H), lon, lat)
        np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-15)
        assert np.abs(pixels_from_rays(rays, (W, H), lon, lat) - pixels).max() < 1e-12
    truth = lenssim.render(make_scene(dict(CAMERA), [{"type": "sphere", "position": [9.0, 0.0, 0.0]}], spp=1)).truth
    rays = lenssim.unproject(pixels, truth, frame="camera")
    assert np.abs(pixels_from_rays(rays, (W, H)) - pixels).max() < 1e-12
    centre = np.asarray(truth["camera"]["camera_centre_world"])
    back = lenssim.project(centre + 7.0 * lenssim.unproject(pixels, truth), truth)
    assert np.abs(back - pixels).max() < 1e-8


def test_the_map_is_the_issues_formula():
    """u = (lon/2π + ½)·W − ½, v = (½ − lat/π)·H − ½ with lon = atan2(x, z), lat = atan2(−y, √(x² + z²))."""
    size = (W, H)
    rays = {
        "+z (ahead)": ([0.0, 0.0, 1.0], [(W - 1) / 2, (H - 1) / 2]),
        "+x (right)": ([2.0, 0.0, 0.0], [3 * W / 4 - 0.5, (H - 1) / 2]),
        "-x (left)": ([-1.0, 0.0, 0.0], [W / 4 - 0.5, (H - 1) / 2]),
        "-y (up)": ([0.0, -1.0, 0.0], [(W - 1) / 2, -0.5]),
        "+y (down)": ([0.0, 3.0, 0.0], [(W - 1) / 2, H - 0.5]),
        "lon 45°, lat 30°": (
            [math.cos(math.pi / 6) * math.sin(math.pi / 4), -0.5, math.cos(math.pi / 6) / 2**0.5],
            [449.5, 119.5],
        ),
        "lon -135°, lat -60°": ([-0.5 * 2**-0.5, math.sin(math.pi / 3), -0.5 * 2**-0.5], [89.5, 299.5]),
    }
    for name, (ray, uv) in rays.items():
        assert pixels_from_rays([ray], size)[0] == pytest.approx(uv, abs=1e-9), name
    behind = pixels_from_rays([[0.0, 0.0, -1.0], [-0.0, 0.0, -1.0]], size)  # the seam: both edges
    assert sorted(behind[:, 0]) == [-0.5, W - 0.5] and (behind[:, 1] == (H - 1) / 2).all()
    # a window maps linearly: its corners are the image's corners
    lon, lat = (-1.0, 0.5), (-0.2, 0.6)
    corner_rays = rays_from_pixels([[-0.5, -0.5], [W - 0.5, H - 0.5]], size, lon, lat)
    lon_c = np.arctan2(corner_rays[:, 0], corner_rays[:, 2])
    lat_c = np.arctan2(-corner_rays[:, 1], np.hypot(corner_rays[:, 0], corner_rays[:, 2]))
    np.testing.assert_allclose(lon_c, [-1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(lat_c, [0.6, -0.2], atol=1e-15)
    # outside: no pixel for a ray outside the window, no ray for a pixel outside the image
    assert np.isnan(pixels_from_rays([[math.sin(0.6), 0.0, math.cos(0.6)]], size, lon, lat)).all()
    assert np.isnan(rays_from_pixels([[-0.6, 10.0], [10.0, H - 0.4]], size)).all()
    assert np.isfinite(rays_from_pixels([[-0.5, 10.0], [10.0, H - 0.5]], size)).all()
    check_window((-math.pi, math.pi), (-math.pi / 2, math.pi / 2))  # the full sphere is a window
    for bad in [
        ((0.0, 0.0), (-0.1, 0.1)),
        ((-3.2, 0.0), (-0.1, 0.1)),
        ((0.0, 1.0), (0.2, 0.1)),
        ((0.0, 1.0), (-1.6, 0)),
    ]:
        with pytest.raises(ValueError, match="range must satisfy"):
            check_window(*bad)


def test_depth_is_the_distance_along_the_ray(tmp_path):
    """The depth map of a floor 1.2 m below the camera: each pixel's distance along its ray,
    1.2/(−d_y) for the world direction d of its centre (lenssim.unproject), not camera z; the
    truth says so. The EXR's header has R, t and the truth, and no K or P."""
    floor = {"type": "rectangle", "scale": [200.0, 200.0, 1.0], "rotation_deg": [-90.0, 0.0, 0.0]}
    table = dict(CAMERA, resolution=[180, 90])
    scene = make_scene(table, [floor], spp=1, extra={"render": {"spp": 1, "depth_map": True}})
    result = lenssim.render(scene)
    assert "distance along the chief ray" in result.truth["depth"]["definition"]
    v, u = np.mgrid[0:90, 0:180].astype(np.float64)
    rays = lenssim.unproject(np.stack([u.ravel(), v.ravel()], -1), result.truth).reshape(90, 180, 3)
    down = rays[..., 1] < -0.2  # at least 11.5° below the horizon
    expected = 1.2 / -rays[..., 1]
    np.testing.assert_allclose(result.depth[down], expected[down], rtol=2e-5)
    z = (rays @ np.asarray(result.truth["camera"]["R"]).T)[..., 2]
    assert np.abs(result.depth[down] * z[down] - expected[down]).max() > 1.0  # camera z would be far off
    assert np.isinf(result.depth[rays[..., 1] > 0.05]).all()  # the sky: no surface

    path = tmp_path / "eq.toml"
    path.write_text(scene_toml({"spp": 1}, dict(table, resolution=[36, 18]), [floor]))
    assert main(["render", str(path), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    _, header = read_exr(tmp_path / "out" / "eq.exr")
    assert "K" not in header and "P" not in header and header["lenssim_camera_model"] == "equirectangular"
    np.testing.assert_allclose(header["R"], result.truth["camera"]["R"], atol=1e-7)
    assert json.loads(header["lenssim_truth"])["camera"]["K"] is None


def test_vanishing_points_and_horizon_on_the_sphere():
    """Each world axis's vanishing point is the image of its direction (and its antipode's), the
    horizon the great circle of directions ⟂ the ground normal, at the latitude the truth's
    definition gives."""
    truth = lenssim.render(make_scene(dict(CAMERA), [{"type": "sphere", "position": [9.0, 0.0, 0.0]}], spp=1)).truth
    centre = np.asarray(truth["camera"]["camera_centre_world"])
    for entry in truth["vanishing_points"]:
        d = np.asarray(entry["direction"])
        assert entry["pixel"] == pytest.approx(lenssim.project([centre + 1e3 * d], truth)[0], abs=1e-9)
        assert entry["antipode_pixel"] == pytest.approx(lenssim.project([centre - 1e3 * d], truth)[0], abs=1e-9)
    horizon = truth["horizon"]
    assert horizon["line"] is None
    n = np.asarray(horizon["normal_camera"])
    lon = np.linspace(-3.1, 3.1, 50)
    lat = np.arctan((n[0] * np.sin(lon) + n[2] * np.cos(lon)) / n[1])
    pixels = np.stack([(lon / (2 * np.pi) + 0.5) * W - 0.5, (0.5 - lat / np.pi) * H - 0.5], -1)
    rays = lenssim.unproject(pixels, truth)
    np.testing.assert_allclose(rays @ np.asarray(horizon["normal"]), 0.0, atol=1e-12)


def test_a_moving_camera_with_a_global_shutter_moves_its_rays():
    """A camera turning about the world's vertical during a global exposure smears an emitter
    along the longitude by the turn: a uniform smear from the centre's image at the exposure's
    start to its image at the end (the truth's exposure poses), centred between them, of variance
    L²/12 for its length L (measured: centroid 0.03 px off the middle, length within 1 %)."""
    table = dict(
        CAMERA,
        resolution=[360, 180],  # 1 px per degree
        position=[0.0, 0.0, 0.0],
        look_at=[0.0, 0.0, 1.0],
        up=[0.0, 1.0, 0.0],
        shutter={"type": "global", "exposure_ms": 100.0},
        motion={"angular_velocity_deg_s": [0.0, 300.0, 0.0]},  # 30° in the exposure
    )
    centre = [[3.0 * math.sin(0.4), 0.0, 3.0 * math.cos(0.4)]]
    result = lenssim.render(make_scene(table, emitters(centre, 0.1), spp=64))
    exposure = result.truth["exposure"]
    assert exposure["moving"]
    still = {k: v for k, v in result.truth.items() if k != "exposure"}
    start, end = (
        lenssim.project(centre, dict(still, camera=dict(still["camera"], R=exposure["R"][i], t=exposure["t"][i])))[0]
        for i in (0, 2)
    )
    assert abs(end[0] - start[0]) == pytest.approx(30.0, rel=1e-9) and end[1] == pytest.approx(start[1])
    c, var, total = moments(result.image, 0.5 * (start + end), 24)
    assert total > 0
    assert c == pytest.approx(0.5 * (start + end), abs=0.2)
    cap_px = math.degrees(math.asin(0.1 / 3.0))  # the disk of radius ρ adds ρ²/4 to the variance
    assert math.sqrt(12 * var[0] - 3 * cap_px**2) == pytest.approx(30.0, rel=0.02)


@pytest.mark.parametrize(
    ("camera", "tables", "key", "words"),
    [
        ({"fx_px": 300.0}, None, "camera.fx_px", "equirectangular"),
        ({"f_number": 2.8}, None, "camera.f_number", "equirectangular"),
        ({"principal_point_px": [10.0, 5.0]}, None, "camera.principal_point_px", "equirectangular"),
        ({"focal_length_mm": 8.0}, None, "camera.focal_length_mm", "equirectangular"),
        ({"aperture_diameter_mm": 2.0}, None, "camera.aperture_diameter_mm", "equirectangular"),
        ({"longitude_range_deg": [10.0, 10.0]}, None, "camera.longitude_range_deg", "lo < hi"),
        ({"longitude_range_deg": [-190.0, 10.0]}, None, "camera.longitude_range_deg", "-180"),
        ({"longitude_range_deg": [0.0, 181.0]}, None, "camera.longitude_range_deg", "180"),
        ({"latitude_range_deg": [30.0, -30.0]}, None, "camera.latitude_range_deg", "lo < hi"),
        ({"latitude_range_deg": [-91.0, 0.0]}, None, "camera.latitude_range_deg", "-90"),
        ({}, {"lens.distortion": {"k1": -0.1}}, "lens.distortion", "equirectangular"),
        ({}, {"lens.diffraction": {}}, "lens.diffraction", "equirectangular"),
        ({}, {"sensor": {"preset": "sony_icx285al"}}, "sensor", "f-number"),
        (
            {"model": "pinhole", "fx_px": 10.0, "longitude_range_deg": [-90.0, 90.0]},
            None,
            "camera.longitude_range_deg",
            "only applies",
        ),
    ],
)
def test_what_the_sphere_has_no_use_for_is_one_line(tmp_path, capsys, camera, tables, key, words):
    path = tmp_path / "bad.toml"
    cam = {"model": "equirectangular", "resolution": [16, 8], "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0]}
    path.write_text(
        scene_toml({"spp": 1}, dict(cam, **camera), [{"type": "sphere", "position": [0.0, 0.0, 3.0]}], tables=tables)
    )
    assert main(["render", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and words in err, err
    assert not (tmp_path / "out").exists()


def test_calib_make_refuses_the_sphere(tmp_path, capsys):
    """A calibration dataset is written on K (OpenCV, COLMAP, Kalibr, Basalt): refused before anything is written."""
    path = tmp_path / "calib.toml"
    path.write_text(
        scene_toml(
            {"spp": 1},
            {
                "model": "equirectangular",
                "resolution": [64, 32],
                "position": [0.0, 0.0, -0.8],
                "look_at": [0.0, 0.0, 0.0],
            },
            [],
            tables={"calib.target": {"type": "checkerboard", "cols": 5, "rows": 4, "square_mm": 30.0}},
            lights=[{"type": "constant", "radiance": 1.0}],
        )
    )
    assert main(["calib", "make", str(path), "--views", "2", "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "camera.model" in err and "equirectangular" in err, err
    assert not (tmp_path / "out").exists()


def test_the_readers_of_K_refuse_a_camera_without_one():
    """The calibration exports read a camera's K: each says in words that there is none."""
    from lenssim.formats import basalt, colmap, kalibr, opencv_yaml

    camera = make_scene(dict(CAMERA), [{"type": "sphere"}]).camera
    with pytest.raises(ValueError, match="no projection matrix"):
        _ = camera.P
    cam = {"K": None, "image_size": [W, H], "distortion": {"model": "none"}}
    for call, error in [
        (colmap.colmap_camera, colmap.ColmapUnsupported),
        (kalibr.kalibr_camera, kalibr.KalibrUnsupported),
        (basalt.basalt_camera, basalt.BasaltUnsupported),
    ]:
        with pytest.raises(error, match="no K"):
            call(cam)
    with pytest.raises(ValueError, match="no K"):
        opencv_yaml._camera_keys(cam, {}, "")
