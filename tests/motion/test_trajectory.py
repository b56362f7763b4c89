"""Camera trajectories (lenssim.motion.trajectory) against scipy's rotations and splines, their
derivatives against central finite differences, the kernel's pose table, and bad input.

References: ``scipy.spatial.transform`` (Rotation.from_rotvec for exp([ω]×t), Slerp,
RotationSpline) and ``scipy.interpolate.CubicSpline``; the derivatives are checked against
central differences of the poses (error O(h²) plus rounding O(ε/h)), with tolerances a few times
the errors measured here (noted beside each).
"""

from __future__ import annotations

import numpy as np
import pytest
from motion_helpers import CLI_SCENE
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from lenssim.base.errors import ConfigError
from lenssim.camera import frames
from lenssim.motion import trajectory as tr

H = 1e-5  # finite-difference step, s


def random_keyframes(k=6, seed=1):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.1, 0.3, k))
    rotations = Rotation.from_rotvec(rng.normal(0.0, 0.5, (k, 3))).as_matrix()
    centres = rng.normal(0.0, 1.0, (k, 3))
    return times, rotations, centres


def hand_held(n_keys=11, duration=1.0):
    """A hand-held-like camera over ``duration`` s: keyframes at 10 Hz of a camera drifting at
    0.2 m/s with 1-2 cm shake at 1.3-2.1 Hz, looking at a wandering point 1 m ahead with a
    wobbling up (up to 42°/s, 0.4 m/s)."""
    t = np.linspace(0.0, duration, n_keys)
    tau = 2 * np.pi
    centre = np.stack(
        [
            0.2 * t + 0.02 * np.sin(tau * 1.3 * t),
            0.015 * np.sin(tau * 2.1 * t + 1.0),
            -1.0 + 0.01 * np.sin(tau * 1.7 * t + 2.0),
        ],
        axis=1,
    )
    target = np.stack([0.05 * np.sin(tau * 0.9 * t), 0.03 * np.sin(tau * 1.1 * t + 0.5), np.zeros_like(t)], axis=1)
    up = np.stack([0.05 * np.sin(tau * 1.9 * t), np.ones_like(t), np.zeros_like(t)], axis=1)
    rotations = np.stack([frames.rotation_look_at(c, g, u).T for c, g, u in zip(centre, target, up, strict=True)])
    return t, rotations, centre


def angle_between(r_a, r_b):
    """The rotation angle (rad) of r_aᵀ·r_b for stacks of rotation matrices."""
    return (Rotation.from_matrix(r_a).inv() * Rotation.from_matrix(r_b)).magnitude()


def finite_differences(trajectory, t, h=H):
    """(ω_world, v, a) by central differences of the poses at t (s)."""
    r_plus, c_plus = trajectory.pose(t + h)
    r_minus, c_minus = trajectory.pose(t - h)
    r_mid, c_mid = trajectory.pose(t)
    skew = (r_plus - r_minus) / (2 * h) @ np.transpose(r_mid, (0, 2, 1))  # dR/dt·Rᵀ = [ω]×
    omega = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
    return omega, (c_plus - c_minus) / (2 * h), (c_plus - 2 * c_mid + c_minus) / h**2


# -- constant velocity ----------------------------------------------------------------------------
R0 = frames.rotation_look_at([0.3, 0.2, -2.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]).T
C0 = np.array([0.3, 0.2, -2.0])
V = np.array([0.3, -0.1, 0.2])
OMEGA = np.array([0.4, 1.2, -0.7])


def test_constant_velocity_matches_scipy_rotvec_composition():
    cv = tr.ConstantVelocity(R0, C0, V, OMEGA)
    t = np.linspace(-3.0, 3.0, 61)
    rotation, centre = cv.pose(t)
    expected = (Rotation.from_rotvec(t[:, None] * OMEGA) * Rotation.from_matrix(R0)).as_matrix()
    assert np.abs(rotation - expected).max() < 1e-14  # measured 7e-16
    assert np.abs(centre - (C0 + t[:, None] * V)).max() == 0.0
    assert not cv.is_static
    r_zero, c_zero = cv.pose(0.0)
    assert r_zero.shape == (3, 3) and np.array_equal(r_zero, R0) and np.array_equal(c_zero, C0)


def test_constant_velocity_derivatives():
    cv = tr.ConstantVelocity(R0, C0, V, OMEGA)
    t = np.linspace(-1.0, 1.0, 41)
    omega, v, a = finite_differences(cv, t)
    assert np.abs(cv.angular_velocity_world(t) - OMEGA).max() == 0.0
    assert np.abs(omega - OMEGA).max() < 5e-10  # measured 5.9e-11
    assert np.abs(cv.linear_velocity(t) - v).max() < 2e-10  # measured 1.6e-11
    assert np.abs(cv.linear_acceleration(t)).max() == 0.0 and cv.linear_acceleration(t).shape == (41, 3)
    rotation, _ = cv.pose(t)
    assert np.abs(cv.angular_velocity_camera(t) - np.einsum("nji,j->ni", rotation, OMEGA)).max() < 1e-15


def test_constant_velocity_zero_is_static():
    cv = tr.ConstantVelocity(R0, C0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert cv.is_static
    rotation, centre = cv.pose(np.array([-1.0, 0.0, 2.5]))
    assert np.array_equal(rotation, np.broadcast_to(R0, (3, 3, 3))) and np.array_equal(centre, np.tile(C0, (3, 1)))
    assert not tr.ConstantVelocity(R0, C0, [0.0, 0.0, 1e-9], [0.0, 0.0, 0.0]).is_static


# -- keyframes ------------------------------------------------------------------------------------
def test_linear_keyframes_match_scipy_slerp_and_interp():
    times, rotations, centres = random_keyframes()
    kf = tr.Keyframes(times, rotations, centres, "linear")
    t = np.concatenate([times, np.linspace(times[0], times[-1], 301)])
    rotation, centre = kf.pose(t)
    expected = Slerp(times, Rotation.from_matrix(rotations))(t).as_matrix()
    assert np.abs(rotation - expected).max() < 1e-14  # measured 2.8e-16
    for axis in range(3):
        assert np.abs(centre[:, axis] - np.interp(t, times, centres[:, axis])).max() < 1e-14
    r_knots, c_knots = kf.pose(times)
    assert np.abs(r_knots - rotations).max() < 1e-14 and np.abs(c_knots - centres).max() < 1e-15


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
def test_keyframes_held_outside_with_zero_derivatives(interpolation):
    times, rotations, centres = random_keyframes()
    kf = tr.Keyframes(times, rotations, centres, interpolation)
    before, after = np.array([times[0] - 5.0, times[0] - 1e-9]), np.array([times[-1] + 1e-9, times[-1] + 7.0])
    r_b, c_b = kf.pose(before)
    r_a, c_a = kf.pose(after)
    assert np.abs(r_b - rotations[0]).max() < 1e-14 and np.abs(c_b - centres[0]).max() < 1e-15
    assert np.abs(r_a - rotations[-1]).max() < 1e-14 and np.abs(c_a - centres[-1]).max() < 1e-14
    outside = np.concatenate([before, after])
    for derivative in (
        kf.angular_velocity_world,
        kf.angular_velocity_camera,
        kf.linear_velocity,
        kf.linear_acceleration,
    ):
        assert np.array_equal(derivative(outside), np.zeros((4, 3)))
    # at the ends themselves: the first and the last segment's motion
    assert np.all(np.linalg.norm(kf.linear_velocity(times[[0, -1]]), axis=1) > 0.1)


def test_cubic_keyframes_match_scipy_splines_at_and_between_knots():
    times, rotations, centres = random_keyframes()
    kf = tr.Keyframes(times, rotations, centres, "cubic")
    t = np.concatenate([times, np.linspace(times[0], times[-1], 301)])
    rotation, centre = kf.pose(t)
    spline = RotationSpline(times, Rotation.from_matrix(rotations))
    assert np.abs(rotation - spline(t).as_matrix()).max() < 1e-14
    first = (centres[1] - centres[0]) / (times[1] - times[0])
    last = (centres[-1] - centres[-2]) / (times[-1] - times[-2])
    positions = CubicSpline(times, centres, axis=0, bc_type=((1, first), (1, last)))
    assert np.abs(centre - positions(t)).max() < 1e-14
    assert np.abs(kf.linear_velocity(t) - positions(t, 1)).max() < 1e-13
    assert np.abs(kf.linear_acceleration(t) - positions(t, 2)).max() < 1e-12
    assert np.abs(kf.angular_velocity_camera(t) - spline(t, 1)).max() < 1e-13
    r_knots, c_knots = kf.pose(times)
    assert np.abs(r_knots - rotations).max() < 1e-14 and np.abs(c_knots - centres).max() < 1e-14
    # the end conditions: the end segments' mean rates, as RotationSpline's
    assert np.abs(kf.linear_velocity(times[[0, -1]]) - [first, last]).max() < 1e-12


def test_two_cubic_keyframes_move_as_linear_ones():
    times, rotations, centres = random_keyframes(k=2)
    cubic, linear = tr.Keyframes(times, rotations, centres, "cubic"), tr.Keyframes(times, rotations, centres)
    t = np.linspace(times[0], times[1], 51)
    assert np.abs(angle_between(cubic.pose(t)[0], linear.pose(t)[0])).max() < 1e-14
    assert np.abs(cubic.pose(t)[1] - linear.pose(t)[1]).max() < 1e-14
    assert np.abs(cubic.angular_velocity_world(t) - linear.angular_velocity_world(t)).max() < 1e-12


@pytest.mark.parametrize(
    "interpolation, omega_tol, v_tol, a_tol",
    [
        ("linear", 2e-8, 1e-9, 0.0),  # measured 2.2e-9, 1.2e-10 (the acceleration is 0 by definition)
        ("cubic", 1e-7, 2e-7, 1e-4),  # measured 2.2e-8, 5.6e-8, 2.7e-5
    ],
)
def test_keyframe_derivatives_match_finite_differences(interpolation, omega_tol, v_tol, a_tol):
    times, rotations, centres = random_keyframes()
    kf = tr.Keyframes(times, rotations, centres, interpolation)
    t = np.linspace(times[0] + 1e-3, times[-1] - 1e-3, 500)
    t = t[np.min(np.abs(t[:, None] - times[None, :]), axis=1) > 3 * H]  # no difference across a knot
    omega, v, a = finite_differences(kf, t)
    assert np.abs(kf.angular_velocity_world(t) - omega).max() < omega_tol
    assert np.abs(kf.linear_velocity(t) - v).max() < v_tol
    if interpolation == "cubic":
        assert np.abs(kf.linear_acceleration(t) - a).max() < a_tol
    else:
        assert np.array_equal(kf.linear_acceleration(t), np.zeros_like(t[:, None] * [0, 0, 0]))
    rotation, _ = kf.pose(t)
    camera = np.einsum("nji,nj->ni", rotation, kf.angular_velocity_world(t))
    assert np.abs(kf.angular_velocity_camera(t) - camera).max() < 1e-13


def test_linear_keyframe_velocity_at_a_knot_is_the_next_segment():
    times, rotations, centres = random_keyframes()
    kf = tr.Keyframes(times, rotations, centres)
    knot = times[2:3]
    after = kf.linear_velocity(knot + 1e-6)
    before = kf.linear_velocity(knot - 1e-6)
    assert np.array_equal(kf.linear_velocity(knot), after) and not np.allclose(after, before)
    assert np.array_equal(kf.angular_velocity_camera(knot), kf.angular_velocity_camera(knot + 1e-6))
    # and the last keyframe takes the last segment's
    assert np.array_equal(kf.linear_velocity(times[-1:]), kf.linear_velocity(times[-1:] - 1e-6))


def test_identical_keyframes_are_static():
    times = [0.0, 0.5, 1.0]
    assert tr.Keyframes(times, np.tile(R0, (3, 1, 1)), np.tile(C0, (3, 1)), "cubic").is_static
    moved = np.tile(C0, (3, 1))
    moved[2, 0] += 1e-6
    assert not tr.Keyframes(times, np.tile(R0, (3, 1, 1)), moved).is_static


# -- the pose table and its slerp -------------------------------------------------------------------
def test_pose_table_reproduces_constant_velocity():
    cv = tr.ConstantVelocity(R0, C0, V, OMEGA)
    table = tr.pose_table(cv, -0.25, 0.75, 1024)
    assert table.quaternions.shape == (1024, 4) and table.centres_world.shape == (1024, 3)
    assert np.all(np.einsum("ij,ij->i", table.quaternions[1:], table.quaternions[:-1]) >= 0)
    t = np.random.default_rng(3).uniform(-0.25, 0.75, 20000)
    rotation, centre = tr.slerp_table(table, t)
    exact_rotation, exact_centre = cv.pose(t)
    assert np.abs(rotation - exact_rotation).max() < 1e-12  # measured 6.7e-16
    assert np.abs(centre - exact_centre).max() < 1e-12  # measured 4.4e-16
    # held at the table's ends
    r_end, c_end = tr.slerp_table(table, np.array([-1.0, 2.0]))
    assert np.abs(r_end - cv.pose(np.array([-0.25, 0.75]))[0]).max() < 1e-14


def test_slerp_table_is_scipy_slerp_of_the_table():
    times, rotations, centres = random_keyframes()
    table = tr.pose_table(tr.Keyframes(times, rotations, centres, "cubic"), times[0], times[-1], 64)
    t = np.linspace(times[0], times[-1], 1001)
    rotation, centre = tr.slerp_table(table, t)
    reference = Slerp(table.times_s, Rotation.from_quat(table.quaternions, scalar_first=True))(t)
    assert np.abs(rotation - reference.as_matrix()).max() < 1e-14  # measured 1.1e-15
    for axis in range(3):
        assert np.abs(centre[:, axis] - np.interp(t, table.times_s, table.centres_world[:, axis])).max() < 1e-14


def test_pose_table_of_a_hand_held_cubic_within_measured_error():
    times, rotations, centres = hand_held()
    kf = tr.Keyframes(times, rotations, centres, "cubic")
    table = tr.pose_table(kf, 0.0, 1.0, 1024)
    t = np.random.default_rng(0).uniform(0.0, 1.0, 50000)
    rotation, centre = tr.slerp_table(table, t)
    exact_rotation, exact_centre = kf.pose(t)
    # measured 1.26e-6 rad and 4.2e-7 m (200 000 times); O(Δt²): 2.0e-5 rad at n = 256
    assert angle_between(rotation, exact_rotation).max() < 1.5e-6
    assert np.linalg.norm(centre - exact_centre, axis=1).max() < 5e-7
    coarse = tr.slerp_table(tr.pose_table(kf, 0.0, 1.0, 256), t)
    assert angle_between(coarse[0], exact_rotation).max() > 1e-5  # the error is the sampling's, not zero


def test_continuous_signs():
    q = Rotation.from_rotvec(np.linspace(0, 1, 5)[:, None] * [0.0, 0.0, 2.0]).as_quat(scalar_first=True)
    flipped = q * np.array([1, -1, -1, 1, -1])[:, None]
    assert np.array_equal(tr.continuous_signs(flipped), q)


def test_pose_table_needs_an_interval():
    cv = tr.ConstantVelocity(R0, C0, V, OMEGA)
    for args in ((0.0, 0.0, 16), (0.0, 1.0, 1), (0.0, float("nan"), 16)):
        with pytest.raises(ValueError):
            tr.pose_table(cv, *args)


# -- bad input ------------------------------------------------------------------------------------
def keyframe_error(times, rotations, centres, interpolation="linear"):
    with pytest.raises(ConfigError) as info:
        tr.Keyframes(times, rotations, centres, interpolation, source="s.toml")
    message = str(info.value)
    assert "\n" not in message
    return message


def test_bad_keyframes():
    times, rotations, centres = random_keyframes(k=4)
    back = np.array([0.0, 0.25, 0.25, 0.5])
    assert keyframe_error(back, rotations, centres) == (
        "s.toml: camera.motion.keyframes[2].time_s: 0.25 s is not after keyframe 1's 0.25 s "
        "(times must increase strictly)"
    )
    back[2] = 0.2500001
    back[3] = 0.25
    assert "keyframes[3].time_s: 0.25 s is not after keyframe 2's 0.2500001 s" in keyframe_error(
        back, rotations, centres
    )
    back[2] = np.nan
    assert keyframe_error(back, rotations, centres) == (
        "s.toml: camera.motion.keyframes[2].time_s: must be a finite number (got nan)"
    )
    assert keyframe_error(times[:1], rotations[:1], centres[:1]) == (
        "s.toml: camera.motion.keyframes: needs at least 2 keyframes (got 1)"
    )
    assert "3 rotations" in keyframe_error(times[:3], rotations, centres)
    skewed = rotations.copy()
    skewed[3] = skewed[3] * 1.00001
    assert keyframe_error(times, skewed, centres) == (
        "s.toml: camera.motion.keyframes[3].rotation: is not a proper rotation (max |RᵀR − I| = 2e-05, "
        "det = 1.00003; allowed: orthonormal within 1e-06 with det +1)"
    )
    mirrored = rotations.copy()
    mirrored[1] = -mirrored[1]
    assert "det = -1;" in keyframe_error(times, mirrored, centres)
    bad_centres = centres.copy()
    bad_centres[0, 1] = np.inf
    assert keyframe_error(times, rotations, bad_centres).startswith(
        "s.toml: camera.motion.keyframes[0].position: must be 3 finite numbers (got ["
    )
    assert keyframe_error(times, rotations, centres, "spline") == (
        "s.toml: camera.motion.interpolation: unknown interpolation 'spline' (one of linear, cubic)"
    )


def test_rotation_tolerance_is_1e_6():
    times, rotations, centres = random_keyframes(k=2)
    tr.Keyframes(times, rotations * (1 + 4e-7), centres)  # |RᵀR − I| = 8e-7: accepted
    assert "rotation: is not a proper rotation" in keyframe_error(times, rotations * (1 + 6e-7), centres)


def test_bad_constant_velocity():
    with pytest.raises(ConfigError, match=r"^s.toml: camera.motion: the linear velocity must be 3 finite numbers"):
        tr.ConstantVelocity(R0, C0, [0.0, np.nan, 0.0], OMEGA, source="s.toml")
    with pytest.raises(ConfigError, match=r"^camera.motion: the pose at t = 0 is not a proper rotation"):
        tr.ConstantVelocity(-R0, C0, V, OMEGA)


# -- trajectory files -----------------------------------------------------------------------------
HEADER = "t,px,py,pz,qw,qx,qy,qz\n"


def write_csv(tmp_path, body, header=HEADER, name="traj.csv"):
    path = tmp_path / name
    path.write_text(header + body)
    return path


def rows_of(times, rotations, centres):
    q = Rotation.from_matrix(rotations).as_quat(scalar_first=True)
    return "".join(
        ",".join(f"{x:.17g}" for x in (t, *c, *qq)) + "\n" for t, c, qq in zip(times, centres, q, strict=True)
    )


@pytest.mark.parametrize("interpolation", ["linear", "cubic"])
def test_read_trajectory_csv(tmp_path, interpolation):
    times, rotations, centres = random_keyframes()
    body = "# a comment\n\n" + rows_of(times, rotations, centres)
    path = write_csv(tmp_path, body, header="\ufeff# written by a test\n t, px,py,pz,qw,qx,qy,qz \n")
    kf = tr.read_trajectory_csv(path, "traj.csv", "camera.motion.file", interpolation=interpolation)
    reference = tr.Keyframes(times, rotations, centres, interpolation)
    t = np.linspace(times[0] - 0.1, times[-1] + 0.1, 97)
    assert kf.interpolation == interpolation
    assert np.abs(kf.pose(t)[0] - reference.pose(t)[0]).max() < 1e-14
    assert np.abs(kf.pose(t)[1] - reference.pose(t)[1]).max() < 1e-14


def test_read_trajectory_csv_normalises_a_nearly_unit_quaternion(tmp_path):
    path = write_csv(tmp_path, "0,0,0,0,1.0000009,0,0,0\n1,1,0,0,0,0,0.9999991,0\n")
    kf = tr.read_trajectory_csv(path)
    assert np.abs(kf.R_world_from_camera[1] - np.diag([-1.0, 1.0, -1.0])).max() < 1e-15


def csv_error(path, source="traj.csv"):
    with pytest.raises(ConfigError) as info:
        tr.read_trajectory_csv(path, source, "camera.motion.file")
    message = str(info.value)
    assert "\n" not in message
    return message


GOOD = "0,0,0,0,1,0,0,0\n"


@pytest.mark.parametrize(
    "body, message",
    [
        (
            GOOD + "0.5,0,0,0,1,0,0,0\n0.5,0,0,0,1,0,0,0\n",
            "traj.csv:4: t: 0.5 s is not after the previous row's 0.5 s (times must increase strictly)",
        ),
        (
            GOOD + "-1,0,0,0,1,0,0,0\n",
            "traj.csv:3: t: -1.0 s is not after the previous row's 0.0 s (times must increase strictly)",
        ),
        (
            GOOD + "1,0,0,0,0.7,0.7,0,0\n",
            "traj.csv:3: qw,qx,qy,qz: |q| = 0.989949494 (allowed: a unit quaternion, |q| within 1e-06 of 1)",
        ),
        (
            GOOD + "1,0,0,0,1,0,0,2e-3\n",
            "traj.csv:3: qw,qx,qy,qz: |q| = 1.000002 (allowed: a unit quaternion, |q| within 1e-06 of 1)",
        ),
        (GOOD + "1,0,0,1,0,0,0\n", "traj.csv:3: 7 columns (allowed: 8, t,px,py,pz,qw,qx,qy,qz)"),
        (GOOD + "1,0,0,0,1,0,0,0,5\n", "traj.csv:3: 9 columns (allowed: 8, t,px,py,pz,qw,qx,qy,qz)"),
        (GOOD + "1,0,nan,0,1,0,0,0\n", "traj.csv:3: py: 'nan' is not finite (allowed: finite numbers)"),
        (GOOD + "inf,0,0,0,1,0,0,0\n", "traj.csv:3: t: 'inf' is not finite (allowed: finite numbers)"),
        (GOOD + "1,0,0,0,1,0,x,0\n", "traj.csv:3: qy: 'x' is not a number (allowed: finite numbers)"),
        (GOOD + "1,0,0,0,1,0,,0\n", "traj.csv:3: qy: '' is not a number (allowed: finite numbers)"),
        (GOOD, "traj.csv: camera.motion.file: 1 row(s) after the header (allowed: at least 2 keyframes)"),
        ("", "traj.csv: camera.motion.file: 0 row(s) after the header (allowed: at least 2 keyframes)"),
    ],
)
def test_bad_trajectory_rows(tmp_path, body, message):
    assert csv_error(write_csv(tmp_path, body)) == message


def test_bad_trajectory_header(tmp_path):
    assert csv_error(write_csv(tmp_path, GOOD * 2, header="time,x,y,z,qw,qx,qy,qz\n")) == (
        "traj.csv:1: header 'time,x,y,z,qw,qx,qy,qz' is not the trajectory header (allowed: t,px,py,pz,qw,qx,qy,qz)"
    )
    assert csv_error(write_csv(tmp_path, GOOD * 2, header="")) == (  # the data's first row is no header
        "traj.csv:1: header '0,0,0,0,1,0,0,0' is not the trajectory header (allowed: t,px,py,pz,qw,qx,qy,qz)"
    )
    assert csv_error(write_csv(tmp_path, "", header="# only a comment\n")) == (
        "traj.csv: camera.motion.file: no header (allowed: a first line t,px,py,pz,qw,qx,qy,qz, then one row per "
        "keyframe)"
    )


def test_unreadable_trajectory_files(tmp_path):
    assert csv_error(tmp_path / "missing.csv") == "traj.csv: camera.motion.file: file not found"
    assert csv_error(tmp_path) == "traj.csv: camera.motion.file: is a folder, not a file"
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.truncate(17 << 20)  # sparse: costs no disk
    assert csv_error(big) == ("traj.csv: camera.motion.file: is 17.0 MiB; input files of at most 16 MiB are read")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(HEADER.encode() + b"\xff\xfe\n")
    assert csv_error(binary) == "traj.csv: camera.motion.file: is not UTF-8 text (byte 23 is 0xff)"


@pytest.mark.parametrize(
    "motion, csv, message",
    [
        (
            'file = "traj.csv"',
            HEADER + GOOD + "1,0,0,0,0.7,0.7,0,0\n",
            "traj.csv:3: qw,qx,qy,qz: |q| = 0.989949494 (allowed: a unit quaternion, |q| within 1e-06 of 1)",
        ),
        (
            'file = "traj.csv"',
            HEADER + GOOD + "0,0,0,0,1,0,0,0\n",
            "traj.csv:3: t: 0.0 s is not after the previous row's 0.0 s (times must increase strictly)",
        ),
        (
            "[[camera.motion.keyframes]]\ntime_s = 0.5\nposition = [0, 0, -2]\nlook_at = [0, 0, 0]\n"
            "[[camera.motion.keyframes]]\ntime_s = 0.1\nposition = [0, 0, -1]\nlook_at = [0, 0, 0]",
            None,
            "s.toml: camera.motion.keyframes[1].time_s: 0.1 s is not after keyframe 0's 0.5 s (times must increase "
            "strictly)",
        ),
    ],
)
def test_cli_bad_trajectory_exits_2_with_one_line(tmp_path, capsys, monkeypatch, motion, csv, message):
    from lenssim.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(CLI_SCENE.format(shutter="line_delay_us = 10.0", motion=motion))
    if csv is not None:
        (tmp_path / "traj.csv").write_text(csv)
    rc = main(["render", "s.toml", "-o", "out"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].endswith(message), err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
