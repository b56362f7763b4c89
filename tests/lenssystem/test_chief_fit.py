"""Chief rays, spot centroids and the best OpenCV fit of a lens system
(lenssim.lenssystem.chief, .spot, .fit).

References written here: the stop hit of each returned chief ray re-traced with the plain
trace; a mirror-symmetric lens at unit magnification (distortion-free at every field: its chief
ray leaves as it entered, so image height = −object height, and K·X/Z is exact); a dense spot
traced with uniform weights; cv2.projectPoints for OpenCV's model.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lenssim.lenssystem import chief, fit, spot
from lenssim.lenssystem.camera import LensState, focal_lengths_px, focus_lens, image_z_mm, intrinsics
from lenssim.lenssystem.media import model_glass
from lenssim.lenssystem.prescription import AIR, Prescription, Surface
from lenssim.lenssystem.trace import trace_numpy

LENSES = Path(__file__).resolve().parents[2] / "lenses"
WAVELENGTHS = (610.0, 550.0, 465.0)

# (radius, thickness, n_d, aperture diameter); the stop (radius 0) is row 5
DGAUSS = [
    (29.475, 3.76, 1.67, 25.2),
    (84.83, 0.12, 1, 25.2),
    (19.275, 4.025, 1.67, 23),
    (40.77, 3.275, 1.699, 23),
    (12.75, 5.705, 1, 18),
    (0, 4.5, 1, 17.1),
    (-14.495, 1.18, 1.603, 17),
    (40.77, 6.065, 1.658, 20),
    (-20.385, 0.19, 1, 20),
    (437.065, 3.22, 1.717, 20),
    (-39.73, 36.1, 1, 20),
]


def double_gauss() -> Prescription:
    surfaces = tuple(
        Surface(r, t, AIR if n == 1 else model_glass(n, 50.0), d / 2, is_stop=i == 5)
        for i, (r, t, n, d) in enumerate(DGAUSS)
    )
    return Prescription("dgauss", surfaces)


def symmetric_lens() -> Prescription:
    """Mirror-symmetric about its central stop: surface k and 4 − k have opposite radii."""
    g = model_glass(1.6, math.inf)
    return Prescription(
        "symmetric",
        (
            Surface(30.0, 5.0, g, 10.0),
            Surface(100.0, 5.0, AIR, 10.0),
            Surface(0.0, 5.0, AIR, 6.0, is_stop=True),
            Surface(-100.0, 5.0, g, 10.0),
            Surface(-30.0, 40.0, AIR, 10.0),
        ),
    )


def stop_front_singlet() -> Prescription:
    """A stop 25 mm in front of a biconvex singlet (f ≈ 51 mm): strong barrel distortion."""
    g = model_glass(1.5168, 64.17)
    return Prescription(
        "stop-front",
        (Surface(0.0, 25.0, AIR, 6.0, is_stop=True), Surface(51.68, 6.0, g, 15.0), Surface(-51.68, 47.0, AIR, 15.0)),
    )


PITCH = (20e-6, 20e-6)


@pytest.fixture(scope="module")
def dg():
    W, H = 1800, 1200
    pp = ((W - 1) / 2, (H - 1) / 2)
    lens = focus_lens(double_gauss(), WAVELENGTHS, 4.0, 3.0, W, H, PITCH, pp)
    return lens, intrinsics(lens, PITCH, pp), (W, H)


def camera_points(lens, tx, ty, depth_m):
    """Lens-frame points (mm) of camera-frame points depth·(tx, ty, 1)."""
    tx, ty = np.asarray(tx, float), np.asarray(ty, float)
    return lens.lens_from_camera_mm(np.column_stack([tx * depth_m, ty * depth_m, np.full(tx.shape, depth_m)]))


def test_chief_rays_pass_the_stop_centre(dg):
    lens = dg[0]
    rng = np.random.default_rng(4)
    tx, ty = rng.uniform(-0.36, 0.36, 60), rng.uniform(-0.24, 0.24, 60)  # up to the sensor's corners
    pts = camera_points(lens, tx, ty, 3.0)
    stop = lens.prescription.stop_index
    front = dataclasses.replace(lens.prescription, surfaces=lens.prescription.surfaces[: stop + 1])
    for w in WAVELENGTHS:
        rays = chief.chief_rays(lens, w, pts)
        assert rays.valid.all()
        hit, _, alive = trace_numpy(front, w, rays.origin_mm, rays.direction)
        assert alive.all()
        assert np.hypot(hit[:, 0], hit[:, 1]).max() < 1e-9
        assert np.abs(hit[:, 2] - lens.prescription.vertex_z_mm()[stop]).max() < 1e-12
    # points at infinity (directions) too
    rays = chief.chief_rays(lens, 550.0, directions=np.column_stack([-tx, -ty, np.ones_like(tx)]))
    hit, _, _ = trace_numpy(front, 550.0, rays.origin_mm, rays.direction)
    assert rays.valid.all() and np.hypot(hit[:, 0], hit[:, 1]).max() < 1e-9


def test_the_axis_images_on_the_principal_point(dg):
    lens, K, _ = dg
    pp = (K[0, 2], K[1, 2])
    for w in WAVELENGTHS:
        on_axis = chief.chief_rays(lens, w, camera_points(lens, [0.0], [0.0], 2.0)).sensor_mm
        assert np.abs(chief.sensor_to_pixel(on_axis, pp, PITCH) - pp).max() < 1e-12
        at_inf = chief.chief_rays(lens, w, directions=[[0.0, 0.0, 1.0]]).sensor_mm
        assert np.abs(chief.sensor_to_pixel(at_inf, pp, PITCH) - pp).max() < 1e-12
    centroid, n = spot.spot_centroids(lens, 550.0, camera_points(lens, [0.0], [0.0], 2.0))
    assert n[0] > 500 and np.abs(chief.sensor_to_pixel(centroid, pp, PITCH) - pp).max() < 1e-9


def test_distortion_free_symmetric_lens_images_as_k_x_over_z():
    """At 1:1 a mirror-symmetric lens has no distortion: its chief hits are K·X/Z (1e-3 px) over a
    wide field, whereas the double Gauss's are not (its distortion is measured, > 1 px)."""
    p = symmetric_lens()
    w = 550.0
    from scipy.optimize import brentq

    from lenssim.lenssystem.camera import efl_mm, entrance_pupil_z_mm

    ep_z = entrance_pupil_z_mm(p, w)
    z_stop = p.vertex_z_mm()[2]
    # the object plane whose paraxial image is its mirror image about the stop
    z_obj = brentq(lambda z: image_z_mm(p, w, z, ep_z, 1.0) - (2 * z_stop - z), -300.0, -40.0, xtol=1e-12)
    sensor_z = 2 * z_stop - z_obj
    lens = LensState(p, (w, w, w), sensor_z, 6.0, ep_z, efl_mm(p, w), 4.0, ep_z - z_obj)
    fx, fy = focal_lengths_px(p, w, ep_z, sensor_z, PITCH)
    K = np.array([[fx, 0, 500.0], [0, fy, 400.0], [0, 0, 1]])
    depth_mm = ep_z - z_obj
    tx, ty = np.meshgrid(np.linspace(-0.12, 0.12, 7), np.linspace(-0.1, 0.1, 5))
    pts = np.column_stack([tx.ravel() * depth_mm, ty.ravel() * depth_mm, np.full(tx.size, z_obj)])
    hits = chief.sensor_to_pixel(chief.chief_rays(lens, w, pts).sensor_mm, (500.0, 400.0), PITCH)
    ideal = np.column_stack([K[0, 0] * tx.ravel() + 500.0, K[1, 1] * ty.ravel() + 400.0])
    assert np.abs(hits - ideal).max() < 1e-3
    assert np.abs(hits - 500.0).max() > 500  # a wide field: up to 600 px from the centre


def test_double_gauss_distortion_is_seen(dg):
    lens, K, (W, H) = dg
    hits = chief.sensor_to_pixel(
        chief.chief_rays(lens, 550.0, camera_points(lens, [0.34], [0.22], 3.0)).sensor_mm, (K[0, 2], K[1, 2]), PITCH
    )
    ideal = [K[0, 0] * 0.34 + K[0, 2], K[1, 1] * 0.22 + K[1, 2]]
    assert 1.0 < np.hypot(*(hits[0] - ideal)) < 20.0


def test_no_chief_ray_gives_nan(dg):
    lens = dg[0]
    pts = np.vstack(
        [
            camera_points(lens, [0.1], [0.0], 3.0),  # fine
            lens.lens_from_camera_mm([[0.0, 0.0, -1.0]]),  # behind the camera
            lens.lens_from_camera_mm([[0.0, 0.0, 0.005]]),  # inside the lens
            camera_points(lens, [3.0], [0.0], 3.0),
        ]
    )  # 72°: no ray through the stop's centre
    rays = chief.chief_rays(lens, 550.0, pts)
    assert rays.valid.tolist() == [True, False, False, False]
    assert np.isfinite(rays.sensor_mm[0]).all() and np.isnan(rays.sensor_mm[1:]).all()
    centroid, n = spot.spot_centroids(lens, 550.0, pts)
    assert np.isfinite(centroid[0]).all() and np.isnan(centroid[1:]).all() and n[1:].tolist() == [0, 0, 0]


def dense_centroids(lens, w, point_mm, n=801):
    """(solid-angle weighted, uniform) centroids of a dense grid of rays from the point over a
    disk of 1.6 entrance-pupil radii about the chief aim, and the rays that pass."""
    aim = chief.chief_rays(lens, w, point_mm[None]).aim_mm[0]
    a = 1.6 * lens.efl_mm / lens.f_number / 2
    g = np.linspace(-a, a, n)
    gx, gy = np.meshgrid(g, g)
    keep = gx**2 + gy**2 <= a * a
    target = np.column_stack([aim[0] + gx[keep], aim[1] + gy[keep], np.full(keep.sum(), lens.entrance_pupil_z_mm)])
    xy = chief.to_sensor(lens, w, np.tile(point_mm, (len(target), 1)), target - point_mm)
    ok = np.isfinite(xy).all(axis=1)
    delta = target[ok] - point_mm
    solid = np.abs(delta[:, 2]) / np.linalg.norm(delta, axis=1) ** 3  # dΩ = cos θ dA / d²
    return (solid[:, None] * xy[ok]).sum(axis=0) / solid.sum(), xy[ok].mean(axis=0), ok.sum()


def test_spot_centroids_match_a_dense_independent_trace(dg):
    """The centroid of 32² rays (edge cells 4² each) equals that of ~500 000 rays within 0.003 px,
    for spots ~20 px wide; weighting by solid angle rather than uniformly over the pupil plane
    moves it by up to ~0.006 px here (1.5 m, 3–23° off the axis)."""
    lens, K, _ = dg
    pts = camera_points(lens, [0.05, 0.2, -0.3, 0.34], [0.0, -0.1, 0.2, 0.22], 1.5)  # out of focus (3 m): big spots
    px = PITCH[0] * 1e3
    worst, weighting = 0.0, 0.0
    for w in (610.0, 465.0):
        centroid, n = spot.spot_centroids(lens, w, pts)
        chief_xy = chief.chief_rays(lens, w, pts).sensor_mm
        for i, p in enumerate(pts):
            ref, uniform, m = dense_centroids(lens, w, p)
            assert m > 150000 and n[i] > 1000
            worst = max(worst, float(np.abs(centroid[i] - ref).max() / px))
            weighting = max(weighting, float(np.abs(uniform - ref).max() / px))
        assert np.abs(centroid - chief_xy).max() / px > 0.05  # the spot is not centred on the chief ray
    assert worst < 0.003, worst  # measured 0.0027
    assert 0.002 < weighting < 0.02, weighting  # measured 0.0062 (R), 0.0003 (B)


def test_opencv_model_is_cv2_project_points():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-0.6, 0.6, 200), rng.uniform(-0.45, 0.45, 200)
    K = np.array([[900.0, 0.0, 640.2], [0.0, 905.0, 480.7], [0.0, 0.0, 1.0]])
    c = np.array([0.1, -0.05, 1e-3, -2e-3, 0.01, 0.02, -0.01, 0.005, 1e-3, -1e-3, 2e-3, 5e-4, 0.02, -0.03])
    for n in (5, 8, 12, 14):
        ref, _ = cv2.projectPoints(np.column_stack([x, y, np.ones_like(x)]), np.zeros(3), np.zeros(3), K, c[:n])
        assert np.abs(ref.reshape(-1, 2) - fit.project_normalised(x, y, K, c[:n])).max() < 1e-9


def test_jacobian_matches_differences():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-0.5, 0.5, 40), rng.uniform(-0.4, 0.4, 40)
    K = np.array([[800.0, 0.0, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]])
    c = np.array([0.1, -0.05, 1e-3, -2e-3, 0.01, 0.02, -0.01, 0.005, 1e-3, -1e-3, 2e-3, 5e-4, 0.02, -0.03])
    J = fit.jacobian(x, y, K, c)
    for i in range(14):
        h = 1e-6
        up, down = c.copy(), c.copy()
        up[i] += h
        down[i] -= h
        numeric = ((fit.project_normalised(x, y, K, up) - fit.project_normalised(x, y, K, down)) / (2 * h)).ravel()
        assert np.abs(J[:, i] - numeric).max() < 1e-5 * max(1.0, np.abs(numeric).max())


@pytest.mark.parametrize("which", ["wide", "stop_front"])
def test_opencv_fit_of_a_barrel_lens(which):
    """A lens with known barrel: the 8- and 14-coefficient models fit better than the 5; the
    reported RMS and maximum are those of cv2.projectPoints with the fitted coefficients."""
    cv2 = pytest.importorskip("cv2")
    if which == "wide":
        from lenssim.lenssystem.readers import load_lens

        p, W, H = load_lens(LENSES / "wide.22mm.dat"), 1800, 1200  # Nakamura's 22 mm on a 36 × 24 mm sensor
    else:
        p, W, H = stop_front_singlet(), 1200, 900
    pp = ((W - 1) / 2, (H - 1) / 2)
    lens = focus_lens(p, WAVELENGTHS, None, 3.0, W, H, PITCH, pp)
    K = intrinsics(lens, PITCH, pp)
    result = fit.opencv_fit(lens, K, (W, H), PITCH)
    assert result["points"] == {"R": 432, "G": 432, "B": 432}
    assert result["object_depth_m"] == pytest.approx(3.0)
    tx, ty, grid_px = fit.field_points(lens, K, (W, H), PITCH, lens.focus_distance_mm)
    assert grid_px[0].tolist() == [-0.5, -0.5] and grid_px[-1].tolist() == [W - 0.5, H - 0.5]
    for name, w in zip("RGB", WAVELENGTHS, strict=True):
        models = result["channels"][name]
        g5 = models["opencv5"]
        assert g5["dist_coeffs"][0] < -0.01  # barrel
        assert models["opencv8"]["rms_px"] < 0.5 * g5["rms_px"]
        assert models["opencv14"]["rms_px"] <= models["opencv8"]["rms_px"] * (1 + 1e-6) + 1e-9  # (the ridge)
        # the data: chief hits of the same field points, here traced again
        points, directions = (
            (None, np.column_stack([-tx, -ty, np.ones_like(tx)]))
            if math.isinf(lens.focus_distance_mm)
            else (camera_points(lens, tx, ty, lens.focus_distance_mm * 1e-3), None)
        )
        hits = chief.sensor_to_pixel(chief.chief_rays(lens, w, points, directions).sensor_mm, pp, PITCH)
        if name == "G":  # the grid is placed with G's chief rays: they land on it
            assert np.abs(hits - grid_px).max() < 1e-4
        for model in models.values():
            uv, _ = cv2.projectPoints(
                np.column_stack([tx, ty, np.ones_like(tx)]), np.zeros(3), np.zeros(3), K, np.array(model["dist_coeffs"])
            )
            e = np.hypot(*(uv.reshape(-1, 2) - hits).T)
            # (the chief rays converge to 1e-11 mm at the stop: traced again they agree to ~1e-9 px)
            assert math.sqrt(np.mean(e**2)) == pytest.approx(model["rms_px"], rel=1e-6, abs=1e-8)
            assert e.max() == pytest.approx(model["max_px"], rel=1e-6, abs=1e-8)
    if which == "wide":  # measured: 5 coefficients leave 0.032 px RMS, 0.16 px at the corners; 8 leave 2.4e-5
        assert 0.01 < result["channels"]["G"]["opencv5"]["rms_px"] < 0.1
        assert 0.05 < result["channels"]["G"]["opencv5"]["max_px"] < 0.5


def test_at_infinity_directions_are_the_far_points_limit(dg):
    """Focused at infinity the fit takes directions; the chief rays of far points tend to theirs
    as 1/distance (the parallax of the real pupil's shift off the paraxial centre: 1.6e-3 px at
    1 km, 1.6e-4 px at 10 km for the double Gauss's corner), far points losing no precision."""
    lens, K, _ = dg
    tx, ty = np.linspace(-0.36, 0.36, 9), np.linspace(-0.24, 0.24, 9)
    at_inf = chief.chief_rays(lens, 550.0, directions=np.column_stack([-tx, -ty, np.ones_like(tx)])).sensor_mm
    gap = [
        np.abs(chief.chief_rays(lens, 550.0, camera_points(lens, tx, ty, d)).sensor_mm - at_inf).max()
        / (PITCH[0] * 1e3)
        for d in (1e3, 1e4)
    ]
    assert gap[1] < 3e-4 and gap[0] / gap[1] == pytest.approx(10.0, rel=0.01)
    W, H = 640, 480
    pp = ((W - 1) / 2, (H - 1) / 2)
    pitch = (40e-6, 40e-6)
    lens = focus_lens(stop_front_singlet(), WAVELENGTHS, None, None, W, H, pitch, pp)
    K = intrinsics(lens, pitch, pp)
    result = fit.opencv_fit(lens, K, (W, H), pitch)
    assert result["object_depth_m"] is None and result["points"]["G"] == 432
    g = result["channels"]["G"]
    assert g["opencv5"]["dist_coeffs"][0] < -0.1 and g["opencv8"]["rms_px"] < 0.5 * g["opencv5"]["rms_px"]
    tx, ty, grid_px = fit.field_points(lens, K, (W, H), pitch, math.inf)
    far = chief.chief_rays(lens, 550.0, camera_points(lens, tx, ty, 1000.0)).sensor_mm
    at_inf = chief.chief_rays(lens, 550.0, directions=np.column_stack([-tx, -ty, np.ones_like(tx)])).sensor_mm
    assert np.abs(chief.sensor_to_pixel(at_inf, pp, pitch) - grid_px).max() < 1e-4
    assert np.abs(far - at_inf).max() / (pitch[0] * 1e3) < 1e-3
