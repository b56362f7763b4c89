"""The truth's ``exposure`` entry: when the frame collected light, and where the camera was.

Keys: ``shutter`` (:meth:`lenssim.motion.shutter.Shutter.truth`: type, open_s, exposure_s,
line_delay_s, readout_s, direction, lines, window_s, reference_time_s); ``moving``; and for a
moving camera ``times_s`` with, at each, the pose (``R``, ``t``: world → camera, OpenCV) and what
an IMU on the camera would measure before noise (``imu``: angular velocity in the world and the
camera frame, rad/s; linear velocity and acceleration of the camera centre in the world frame,
m/s and m/s²). For a rolling shutter the times are each readout line's mid-exposure
(``line_start_s`` gives the lines' openings); for a global shutter the window's start, middle and
end. The truth's ``camera`` block holds the pose at ``reference_time_s``; ``pose_t0`` the
scene's pose at t = 0.
"""

from __future__ import annotations

import numpy as np


def _world_to_camera(R_world_from_camera, centres):
    R = np.transpose(R_world_from_camera, (0, 2, 1))
    t = -np.einsum("nij,nj->ni", R, centres)
    return R, t


def pose_at(motion, time_s: float):
    """(R, t) world → camera of ``motion`` at ``time_s``."""
    R_wc, c = motion.pose(np.array([float(time_s)]))
    R, t = _world_to_camera(R_wc, c)
    return R[0], t[0]


def exposure_truth(camera) -> dict:
    shutter, motion = camera.shutter, camera.motion
    W, H = camera.width, camera.height
    out = {"shutter": shutter.truth(W, H), "moving": motion is not None and not motion.is_static}
    if motion is None:
        return out
    if shutter.kind == "rolling":
        lines = np.arange(shutter.lines(W, H))
        times = shutter.line_mid_s(lines)
        out["line_start_s"] = shutter.line_start_s(lines).tolist()
        out["times_are"] = "each readout line's mid-exposure (line 0 read first, in the shutter's direction)"
    else:
        start, end = shutter.window_s(W, H)
        times = np.array([start, 0.5 * (start + end), end])
        out["times_are"] = "the exposure's start, middle and end"
    R_wc, c = motion.pose(times)
    R, t = _world_to_camera(R_wc, c)
    out["times_s"] = times.tolist()
    out["R"] = R.tolist()
    out["t"] = t.tolist()
    out["imu"] = {
        "angular_velocity_world_rad_s": motion.angular_velocity_world(times).tolist(),
        "angular_velocity_camera_rad_s": motion.angular_velocity_camera(times).tolist(),
        "linear_velocity_world_m_s": motion.linear_velocity(times).tolist(),
        "linear_acceleration_world_m_s2": motion.linear_acceleration(times).tolist(),
    }
    R0, t0 = pose_at(motion, 0.0)
    out["pose_t0"] = {"R": R0.tolist(), "t": t0.tolist()}
    return out


def reference_camera(camera):
    """``camera`` with the pose at the shutter's reference time (for the truth's camera block)."""
    if camera.motion is None or camera.shutter is None:
        return camera
    R, t = pose_at(camera.motion, camera.shutter.reference_time_s(camera.width, camera.height))
    return camera.with_pose(R, t)
