"""A moving camera's ground truth against what its renders show.

- A checkerboard under a slow pan and translation, read out by a rolling shutter (30 µs per row
  at 480 rows): OpenCV's corners (findChessboardCornersSB, CALIB_CB_ACCURACY) against
  ``lenssim.project``'s rolling-shutter points, against an independent solution of
  v = proj(X, pose(t(v))) along the trajectory, and against the global-shutter projection at the
  reference pose (the departure the line delay predicts; a line delay fitted to the detections).
- A point light (a small emissive sphere on black) under a rotation about an axis 34° from the
  view, one global exposure of 0.8 s: the streak's end points, chord, centre line, curvature and
  sagitta against the projected trajectory.
- The truth's ``exposure`` entry against the trajectory (lenssim.motion.trajectory) it came from:
  per-line times and poses, IMU rates, the camera block at the reference time.
- Bad shutter and keyframe input: one line, exit 2, no files (CSV rows and keyframe times:
  tests/motion/test_trajectory.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from motion_helpers import CLI_SCENE

import lenssim
from lenssim.frame.projection import project_instant
from lenssim.motion import trajectory as tr
from lenssim.scene.loader import from_dict

# -- the rolling-shutter checkerboard -------------------------------------------------------------
BOARD_W, BOARD_H, BOARD_FX = 640, 480, 600.0
BOARD_DISTANCE_M = 0.4  # 30 mm squares → 45 px
BOARD_OMEGA_DEG_S = np.array([0.0, 60.0, 0.0])  # a pan: du/dt ≈ fx·ω = 628 px/s at the centre
BOARD_VELOCITY_M_S = np.array([0.05, 0.05, 0.2])  # and a translation (0.2 m/s towards the board)
LINE_DELAY_S = 30e-6  # readout 14.4 ms: ±2.9 px of pan across the board
EXPOSURE_S = 1e-4  # 0.06 px of pan while one row is open


def _board_raw(target_objects, rotation, translation, moving: bool) -> dict:
    camera = {
        "model": "pinhole",
        "resolution": [BOARD_W, BOARD_H],
        "fx_px": BOARD_FX,
        "rotation": np.asarray(rotation).tolist(),
        "translation": [float(x) for x in translation],
    }
    if moving:
        camera["motion"] = {
            "angular_velocity_deg_s": BOARD_OMEGA_DEG_S.tolist(),
            "linear_velocity_m_s": BOARD_VELOCITY_M_S.tolist(),
        }
        camera["shutter"] = {"type": "rolling", "exposure_ms": EXPOSURE_S * 1e3, "line_delay_us": LINE_DELAY_S * 1e6}
    return {
        "render": {"spp": 64, "seed": 3, "max_depth": 2},
        "camera": camera,
        "objects": target_objects,
        "lights": [{"type": "constant", "radiance": 1.0}],
    }


def _corners(cv2, image, expected):
    """OpenCV's corners of a rendered board, in the order of ``expected`` (nearest, one to one)."""
    gray = np.clip(image.mean(axis=2) / 0.85 * 250.0 + 0.5, 0, 255).astype(np.uint8)  # white paper → 250
    ok, found = cv2.findChessboardCornersSB(gray, (9, 6), flags=cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_EXHAUSTIVE)
    assert ok
    found = found.reshape(-1, 2).astype(np.float64)
    nearest = np.argmin(np.linalg.norm(expected[:, None] - found[None], axis=2), axis=1)
    assert len(set(nearest.tolist())) == len(expected)
    return found[nearest]


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    """The rolling-shutter render and a static render at its reference pose (the detector's own
    error on the same view), with their corners and truths."""
    cv2 = pytest.importorskip("cv2")
    from lenssim.calib.targets import Target

    folder = tmp_path_factory.mktemp("board")
    target = Target(cols=9, rows=6, square_m=0.03, border=1)
    objects = target.write_assets(folder)
    points = target.object_points()
    centre0 = np.array([4 * 0.03, 2.5 * 0.03, -BOARD_DISTANCE_M])  # facing the board's middle at t = 0
    rolling = lenssim.render(from_dict(_board_raw(objects, np.eye(3), -centre0, True), base_dir=folder))
    truth = rolling.truth
    R_ref, t_ref = np.array(truth["camera"]["R"]), np.array(truth["camera"]["t"])
    static = lenssim.render(from_dict(_board_raw(objects, R_ref, t_ref, False), base_dir=folder))
    rolling_uv = lenssim.project(points, truth)
    global_uv = project_instant(points, truth)
    return {
        "points": points,
        "centre0": centre0,
        "truth": truth,
        "rolling_uv": rolling_uv,
        "global_uv": global_uv,
        "rolling_found": _corners(cv2, rolling.image, rolling_uv),
        "static_found": _corners(cv2, static.image, project_instant(points, static.truth)),
    }


def test_project_rolling_is_the_fixed_point_along_the_trajectory(board):
    """lenssim.project (from the truth's per-line poses) against v = proj(X, pose(t(v))) solved
    here along the constant-velocity trajectory itself: t(v) = v·line_delay + exposure/2."""
    trajectory = tr.ConstantVelocity(np.eye(3), board["centre0"], BOARD_VELOCITY_M_S, np.radians(BOARD_OMEGA_DEG_S))
    K = np.array(board["truth"]["camera"]["K"])
    points = board["points"]
    t = np.full(len(points), board["truth"]["exposure"]["shutter"]["reference_time_s"])
    for _ in range(30):
        rotation, centre = trajectory.pose(t)
        x = np.einsum("nji,nj->ni", rotation, points - centre) @ K.T
        uv = x[:, :2] / x[:, 2:]
        t = uv[:, 1] * LINE_DELAY_S + 0.5 * EXPOSURE_S
    assert np.abs(uv - board["rolling_uv"]).max() < 1e-6  # measured 1e-13 px


def test_rolling_shutter_corners_match_lenssim_project(board):
    """The detections against lenssim.project's rolling-shutter points, next to the detector's
    own error on a static render of the same view (the floor: ~0.02 px mean, ~0.04 px max at
    45 px squares, 64 spp; OpenCV's bias ≈ +0.012 px in u and v)."""
    error = np.linalg.norm(board["rolling_found"] - board["rolling_uv"], axis=1)
    floor = np.linalg.norm(board["static_found"] - board["global_uv"], axis=1)
    print(
        f"rolling: mean {error.mean():.4f} max {error.max():.4f} px; static floor: mean {floor.mean():.4f} "
        f"max {floor.max():.4f} px"
    )
    # measured: rolling mean 0.0235, max 0.0425 px; the static render's mean 0.0209, max 0.0432 px
    assert error.mean() < 0.03 and error.max() < 0.05
    assert error.mean() < floor.mean() + 0.005 and error.max() < floor.max() + 0.01


def test_corners_depart_from_the_global_projection_by_the_predicted_amount(board):
    """Measured departure (detection − global projection at the reference pose) against the
    predicted one (rolling-shutter point − global projection), per corner; and the line delay
    that fits the detections best (least squares of the departures: linear in the line delay)."""
    predicted = board["rolling_uv"] - board["global_uv"]
    measured = board["rolling_found"] - board["global_uv"]
    size = np.linalg.norm(predicted, axis=1)
    assert size.max() > 2.5 and np.ptp(predicted[:, 0]) > 5.0  # measured: up to 2.96 px, u over 5.8 px
    # a global-shutter model misses the detections by far more than the detector's error
    assert np.linalg.norm(measured, axis=1).mean() > 1.0  # measured 1.49 px
    assert np.linalg.norm(measured - predicted, axis=1).max() < 0.05
    # the departure grows with the row (the pan) and the distance from the centre (the approach)
    assert np.corrcoef(predicted[:, 0], measured[:, 0])[0, 1] > 0.999
    assert np.corrcoef(predicted[:, 1], measured[:, 1])[0, 1] > 0.99
    scale = float((measured * predicted).sum() / (predicted * predicted).sum())
    print(f"fitted line delay: {scale * LINE_DELAY_S * 1e6:.3f} µs (truth {LINE_DELAY_S * 1e6:g} µs)")
    assert scale == pytest.approx(1.0, abs=0.005)  # measured 1.0016 (30.05 µs)


@pytest.mark.parametrize("open_s", [0.0, 1000.0])
def test_kernel_rays_follow_the_trajectory_in_a_late_frame(open_s):
    """The ray kernel's pose against the trajectory, one ray per 7th row at times over its line's
    window, for a frame that opens at 0 s and at 1000 s (a sequence's frame 30 000 at 30 fps).
    The kernel's float32 time held 1000 s only to 61 µs (two line delays): its rays were 0.034 px
    off on a 628 px/s pan; counted from the window's start they are 2e-4 px off."""
    import mitsuba as mi

    from lenssim.rendering import engine, raygen
    from lenssim.rendering.renderer import film_dict, sampler_dict

    raw = {
        "camera": {
            "model": "pinhole",
            "resolution": [BOARD_W, BOARD_H],
            "fx_px": BOARD_FX,
            "rotation": np.eye(3).tolist(),
            "translation": [0.0, 0.0, 0.0],
            "motion": {"angular_velocity_deg_s": BOARD_OMEGA_DEG_S.tolist()},
            "shutter": {
                "type": "rolling",
                "open_ms": open_s * 1e3,
                "exposure_ms": EXPOSURE_S * 1e3,
                "line_delay_us": LINE_DELAY_S * 1e6,
            },
        },
        "objects": [{"type": "sphere", "radius": 0.5}],
    }
    camera = from_dict(raw).camera
    engine.set_variant("auto")
    sensor = raygen.make_sensor(camera, film_dict(BOARD_W, BOARD_H), sampler_dict("independent", 1))
    rows = np.arange(0, BOARD_H, 7, dtype=np.float64)
    u = np.full(len(rows), 320.3)
    sample = np.linspace(0.0, 0.999, len(rows))
    ray, _ = sensor.sample_ray(
        mi.Float(sample),
        mi.Float(0.0),
        mi.Point2f(mi.Float((u + 0.5) / BOARD_W), mi.Float((rows + 0.5) / BOARD_H)),
        mi.Point2f(0.5, 0.5),
    )
    direction = np.array(ray.d, np.float64).reshape(3, -1).T
    rotation, _ = camera.motion.pose(open_s + rows * LINE_DELAY_S + sample * EXPOSURE_S)
    expected = np.einsum("nij,nj->ni", rotation, np.linalg.solve(camera.K, np.stack([u, rows, np.ones_like(u)])).T)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    error_px = np.linalg.norm(np.cross(direction, expected), axis=1) * BOARD_FX
    assert error_px.max() < 2e-3, error_px.max()


# -- the point light's streak ---------------------------------------------------------------------
STREAK_W, STREAK_H, STREAK_FX = 160, 120, 150.0
LIGHT_CENTRE = np.array([0.5, 0.3, 2.0])
LIGHT_RADIUS_M = 0.04  # 2.9 px on the image
STREAK_OMEGA_DEG_S = np.array([0.0, 40.0, 60.0])  # about an axis 34° from the view (z)
STREAK_EXPOSURE_S = 0.8


def _streak_profile(image, p0, p1, rho_px, step=0.25, half_width_px=20.0):
    """Measure a streak in the frame of the chord p0 → p1 (s along it from p0, d across it).

    The image is resampled bilinearly on a (s, d) grid of ``step`` px (a pixel-centre lattice
    summed in bins aliases; a bilinear interpolant is the pixel-box profile, smooth). Returns
    (s (n,), flux per unit s (n,), d-centroid per s (n,)). The flux profile of a streak is its
    flux density along the path convolved with the spot's symmetric footprint: at each end it
    crosses half the local level at the end point itself, whatever the spot's size."""
    from scipy.ndimage import map_coordinates

    length = float(np.linalg.norm(p1 - p0))
    e1 = (p1 - p0) / length
    e2 = np.array([-e1[1], e1[0]])
    s = np.arange(-3 * rho_px - 4, length + 3 * rho_px + 4, step)
    d = np.arange(-half_width_px, half_width_px + step / 2, step)
    S, D = np.meshgrid(s, d, indexing="ij")
    xy = p0 + S[..., None] * e1 + D[..., None] * e2
    samples = map_coordinates(image, [xy[..., 1], xy[..., 0]], order=1, mode="constant", cval=0.0)
    flux = samples.sum(axis=1) * step
    with np.errstate(invalid="ignore"):
        centre = (samples * d).sum(axis=1) / samples.sum(axis=1)
    return s, flux, centre


def _half_level_ends(s, flux, rho_px):
    """Where the profile crosses half its level at each end (the level: a line fitted to the
    plateau 2ρ + 2 .. 2ρ + 12 px inside the last lit sample, extrapolated)."""
    lit = np.nonzero(flux > 0.05 * flux.max())[0]
    ends = []
    for edge, inward in ((s[lit[0]], 1), (s[lit[-1]], -1)):
        lo, hi = sorted([edge + inward * (2 * rho_px + 2), edge + inward * (2 * rho_px + 12)])
        plateau = (s > lo) & (s < hi)
        excess = flux - 0.5 * np.polyval(np.polyfit(s[plateau], flux[plateau], 1), s)
        above = np.nonzero(excess > 0)[0]
        i = above[0] if inward == 1 else above[-1]
        j = i - inward
        ends.append(s[j] - excess[j] * (s[i] - s[j]) / (excess[i] - excess[j]))
    return np.array(ends)


def test_point_light_streak_matches_the_projected_trajectory():
    """The streak of a point light under a rotation (global shutter, 0.8 s) against the projected
    trajectory: the point projected with the pose at 8001 times over the exposure.

    Measured on the render (4096 spp) and on an exact ray-cast image (ends within 0.007 px, centre
    line 0.03 px: the method's own error): the ends within 0.05 px, the chord 71.82 vs 71.76 px, the
    centre line within 0.05–0.08 px of the curve, its curvature within 0.3 %, the sagitta 8.14 px
    within 0.02 px. The flux-weighted centroid is the time average of the path weighted by the
    spot's image area, ∝ 1/cos³ of its angle off the axis (an unweighted mean is 0.5 px off on a pan)."""
    raw = {
        "render": {"spp": 4096, "seed": 2, "max_depth": 1},
        "camera": {
            "model": "pinhole",
            "resolution": [STREAK_W, STREAK_H],
            "fx_px": STREAK_FX,
            "rotation": np.eye(3).tolist(),
            "translation": [0.0, 0.0, 0.0],
            "motion": {"angular_velocity_deg_s": STREAK_OMEGA_DEG_S.tolist()},
            "shutter": {"type": "global", "exposure_ms": STREAK_EXPOSURE_S * 1e3},
        },
        "objects": [
            {
                "type": "sphere",
                "center": LIGHT_CENTRE.tolist(),
                "radius": LIGHT_RADIUS_M,
                "material": {"type": "diffuse", "reflectance": 0.0},
                "emitter": {"radiance": 1.0},
            }
        ],
    }
    scene = from_dict(raw)
    image = lenssim.render(scene).image.mean(axis=2).astype(np.float64)

    # the predicted curve, from the trajectory (ConstantVelocity from the pose at t = 0)
    trajectory = tr.ConstantVelocity(np.eye(3), np.zeros(3), np.zeros(3), np.radians(STREAK_OMEGA_DEG_S))
    times = np.linspace(0.0, STREAK_EXPOSURE_S, 8001)
    rotation, centre = trajectory.pose(times)
    x_cam = np.einsum("nji,nj->ni", rotation, LIGHT_CENTRE - centre)
    x = x_cam @ scene.camera.K.T
    curve = x[:, :2] / x[:, 2:]
    p0, p1 = curve[0], curve[-1]
    length = float(np.linalg.norm(p1 - p0))
    e1 = (p1 - p0) / length
    e2 = np.array([-e1[1], e1[0]])
    curve_s, curve_d = (curve - p0) @ e1, (curve - p0) @ e2
    rho = STREAK_FX * LIGHT_RADIUS_M / float(np.linalg.norm(LIGHT_CENTRE))

    s, flux, centre_line = _streak_profile(image, p0, p1, rho)
    s0, s1 = _half_level_ends(s, flux, rho)
    inner = (s > s0 + 2 * rho + 2) & (s < s1 - 2 * rho - 2)  # away from the ends' footprint
    predicted_d = np.interp(s[inner], curve_s, curve_d)
    fit = np.polyfit(s[inner], centre_line[inner], 2)
    fit_predicted = np.polyfit(s[inner], predicted_d, 2)
    ends = [p0 + sv * e1 + np.polyval(fit, sv) * e2 for sv in (s0, s1)]
    chord = float(np.linalg.norm(ends[1] - ends[0]))
    sagitta = np.abs(centre_line[inner]).max()  # the deepest point from the predicted chord
    sagitta_predicted = np.abs(curve_d).max()
    # the sagitta of the fitted parabola over each one's own chord
    parabola = abs(fit[0]) * (0.5 * (s1 - s0)) ** 2
    parabola_predicted = abs(fit_predicted[0]) * (0.5 * length) ** 2
    print(
        f"ends {s0:+.3f} / {s1 - length:+.3f} px along, chord {chord:.3f} vs {length:.3f} px, centre line "
        f"{np.abs(centre_line[inner] - predicted_d).max():.3f} px, curvature {2 * fit[0]:.6f} vs "
        f"{2 * fit_predicted[0]:.6f} /px, sagitta {sagitta:.3f} vs {sagitta_predicted:.3f} px (parabola "
        f"{parabola:.3f} vs {parabola_predicted:.3f} px)"
    )
    assert length > 70 and sagitta_predicted > 8  # a long, curved streak
    assert np.linalg.norm(ends[0] - p0) < 0.15 and np.linalg.norm(ends[1] - p1) < 0.15
    assert chord == pytest.approx(length, abs=0.2)
    assert np.abs(centre_line[inner] - predicted_d).max() < 0.15
    assert fit[0] == pytest.approx(fit_predicted[0], rel=0.01)
    assert sagitta == pytest.approx(sagitta_predicted, abs=0.05)
    assert parabola == pytest.approx(parabola_predicted, rel=0.01)
    # the centroid: the time average, each instant weighted by the spot's area (∝ 1/cos³ off axis)
    v, u = np.mgrid[0:STREAK_H, 0:STREAK_W]
    centroid = np.array([(image * u).sum(), (image * v).sum()]) / image.sum()
    area = (np.linalg.norm(x_cam, axis=1) / x_cam[:, 2]) ** 3
    assert np.linalg.norm(centroid - (curve * area[:, None]).sum(0) / area.sum()) < 0.06  # measured 0.018 px


# -- the truth's exposure entry -------------------------------------------------------------------
def _truth_of(raw: dict) -> tuple[dict, object]:
    """The truth lenssim writes for a scene dict (build_truth, as every render path calls it)."""
    from lenssim.frame.truth import build_truth
    from lenssim.rendering.run_info import RunInfo

    scene = from_dict(raw)
    run = RunInfo(
        variant="scalar_rgb",
        spp=1,
        seed=0,
        sampler="independent",
        samples_per_pixel_taken=1,
        n_channels=3,
        mitsuba_version="-",
        drjit_version="-",
    )
    return build_truth(scene, scene.camera, run), scene


def _keyframes_raw(shutter: dict) -> tuple[dict, tr.Keyframes]:
    """A 32×24 camera on four cubic keyframes (given as R, t), and that trajectory built here."""
    from scipy.spatial.transform import Rotation

    times = np.array([0.0, 0.01, 0.02, 0.03])
    rotvecs = np.array([[0.0, 0.0, 0.0], [0.02, -0.05, 0.01], [0.05, -0.08, 0.03], [0.04, -0.15, 0.02]])
    centres = np.array([[0.0, 0.0, -2.0], [0.01, 0.002, -1.99], [0.03, 0.001, -1.97], [0.04, -0.01, -1.96]])
    R = Rotation.from_rotvec(rotvecs).as_matrix()  # world → camera
    keyframes = [
        {"time_s": float(t), "rotation": r.tolist(), "translation": (-r @ c).tolist()}
        for t, r, c in zip(times, R, centres, strict=True)
    ]
    raw = {
        "camera": {
            "model": "pinhole",
            "resolution": [32, 24],
            "fx_px": 40.0,
            "rotation": R[0].tolist(),
            "translation": (-R[0] @ centres[0]).tolist(),
            "motion": {"keyframes": keyframes, "interpolation": "cubic"},
            "shutter": shutter,
        },
        "objects": [{"type": "sphere", "radius": 0.5}],
        "lights": [{"type": "constant"}],
    }
    return raw, tr.Keyframes(times, np.transpose(R, (0, 2, 1)), centres, "cubic")


def _world_to_camera(trajectory, times):
    rotation, centre = trajectory.pose(times)
    R = np.transpose(rotation, (0, 2, 1))
    return R, -np.einsum("nij,nj->ni", R, centre)


def test_rolling_truth_holds_the_trajectory_at_each_line():
    """A right-to-left rolling shutter (lines are columns: 32), readout_ms → line delay, opening at
    3 ms: each line's opening and mid-exposure, its pose and IMU rates equal the trajectory's;
    the camera block is the pose at the middle of the window; lenssim.project solves the
    fixed point with a column's time."""
    raw, trajectory = _keyframes_raw(
        {"type": "rolling", "open_ms": 3.0, "exposure_ms": 2.0, "readout_ms": 6.2, "direction": "right_to_left"}
    )
    truth, scene = _truth_of(raw)
    exposure = truth["exposure"]
    shutter = exposure["shutter"]
    delay = 6.2e-3 / 31
    assert exposure["moving"] is True
    assert shutter["lines"] == 32 and shutter["direction"] == "right_to_left"
    assert shutter["line_delay_s"] == pytest.approx(delay, rel=1e-12)
    assert shutter["readout_s"] == pytest.approx(6.2e-3, rel=1e-12)
    assert shutter["window_s"] == pytest.approx([3e-3, 3e-3 + 6.2e-3 + 2e-3], rel=1e-12)
    assert shutter["reference_time_s"] == pytest.approx(3e-3 + 0.5 * (6.2e-3 + 2e-3), rel=1e-12)
    starts = 3e-3 + np.arange(32) * delay
    assert np.allclose(exposure["line_start_s"], starts, rtol=0, atol=1e-15)
    times = starts + 1e-3
    assert np.allclose(exposure["times_s"], times, rtol=0, atol=1e-15)
    R, t = _world_to_camera(trajectory, times)
    assert np.abs(np.array(exposure["R"]) - R).max() < 1e-12
    assert np.abs(np.array(exposure["t"]) - t).max() < 1e-12
    imu = exposure["imu"]
    for key, rates in (
        ("angular_velocity_world_rad_s", trajectory.angular_velocity_world(times)),
        ("angular_velocity_camera_rad_s", trajectory.angular_velocity_camera(times)),
        ("linear_velocity_world_m_s", trajectory.linear_velocity(times)),
        ("linear_acceleration_world_m_s2", trajectory.linear_acceleration(times)),
    ):
        assert np.abs(np.array(imu[key]) - rates).max() < 1e-9 * max(1.0, np.abs(rates).max()), key
    assert np.abs(np.array(imu["linear_acceleration_world_m_s2"])).max() > 1.0  # the spline accelerates
    R0, t0 = _world_to_camera(trajectory, [0.0])
    assert np.abs(np.array(exposure["pose_t0"]["R"]) - R0[0]).max() < 1e-12
    R_ref, t_ref = _world_to_camera(trajectory, [shutter["reference_time_s"]])
    cam = truth["camera"]
    assert np.abs(np.array(cam["R"]) - R_ref[0]).max() < 1e-12 and np.abs(np.array(cam["t"]) - t_ref[0]).max() < 1e-12
    assert (
        np.abs(np.array(cam["camera_centre_world"]) - trajectory.pose([shutter["reference_time_s"]])[1][0]).max()
        < 1e-12
    )
    K = np.array(cam["K"])
    assert np.abs(np.array(cam["P"]) - K @ np.column_stack([R_ref[0], t_ref[0]])).max() < 1e-9
    # a column's image point: u = proj(X, pose(t(u))), t(u) = open + (W − 1 − u)·delay + exposure/2
    points = np.array([[0.3, -0.2, 0.1], [-0.4, 0.1, 0.0], [0.0, 0.3, -0.2]])
    u_time = np.full(len(points), shutter["reference_time_s"])
    for _ in range(40):
        Rk, tk = _world_to_camera(trajectory, u_time)
        x = np.einsum("nij,nj->ni", Rk, points) + tk
        uv = (x @ K.T)[:, :2] / x[:, 2:]
        u_time = 3e-3 + (31 - uv[:, 0]) * delay + 1e-3
    assert np.abs(lenssim.project(points, truth) - uv).max() < 1e-4  # the truth's per-line poses, interpolated


def test_global_truth_holds_start_middle_end():
    raw, trajectory = _keyframes_raw({"type": "global", "open_ms": 5.0, "exposure_ms": 10.0})
    truth, _ = _truth_of(raw)
    exposure = truth["exposure"]
    assert exposure["shutter"]["line_delay_s"] == 0.0 and exposure["shutter"]["readout_s"] == 0.0
    assert exposure["times_s"] == pytest.approx([5e-3, 10e-3, 15e-3], abs=1e-15)
    assert "line_start_s" not in exposure
    R, t = _world_to_camera(trajectory, exposure["times_s"])
    assert np.abs(np.array(exposure["R"]) - R).max() < 1e-12 and np.abs(np.array(exposure["t"]) - t).max() < 1e-12
    assert np.abs(np.array(truth["camera"]["R"]) - R[1]).max() < 1e-12
    # a global shutter's project is the instant projection at the reference pose
    points = np.array([[0.3, -0.2, 0.1], [-0.4, 0.1, 0.0]])
    assert np.array_equal(lenssim.project(points, truth), project_instant(points, truth))


# -- bad input ------------------------------------------------------------------------------------
TURN = "angular_velocity_deg_s = [0.0, 10.0, 0.0]"
KEYFRAMES = """\
[[camera.motion.keyframes]]
time_s = 0.0
rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, 2.0]
[[camera.motion.keyframes]]
time_s = 0.01
rotation = [[1.0, 0.001, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, 2.0]"""


@pytest.mark.parametrize(
    "shutter, motion, start, words",
    [
        ("line_delay_us = -5.0", TURN, "s.toml: camera.shutter.line_delay_us: ", ">= 0"),
        ("line_delay_us = nan", TURN, "s.toml: camera.shutter.line_delay_us: ", "finite"),
        ("line_delay_us = inf", TURN, "s.toml: camera.shutter.line_delay_us: ", "finite"),
        ("line_delay_us = -inf", TURN, "s.toml: camera.shutter.line_delay_us: ", "finite"),
        ("readout_ms = -1.0", TURN, "s.toml: camera.shutter.readout_ms: ", ">= 0"),
        ("readout_ms = nan", TURN, "s.toml: camera.shutter.readout_ms: ", "finite"),
        ("line_delay_us = 10.0", KEYFRAMES, "s.toml: camera.motion.keyframes[1].rotation: ", "rotation"),
    ],
)
def test_bad_shutter_or_keyframe_exits_2_with_one_line(tmp_path, capsys, monkeypatch, shutter, motion, start, words):
    from lenssim.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(CLI_SCENE.format(shutter=shutter, motion=motion))
    rc = main(["render", "s.toml", "-o", "out"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    message = lines[0].removeprefix("lenssim: error: ")
    assert message.startswith(start) and words in message, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
