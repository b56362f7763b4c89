"""Exposure over time: camera trajectories (:mod:`.trajectory`) and shutters (:mod:`.shutter`).

Conventions: times in seconds from the frame's t = 0 (the scene's pose is the pose at t = 0
unless keyframes say otherwise); poses as camera → world, ``R_world_from_camera`` (3×3) and the
camera centre ``centre_world`` (m), the OpenCV camera frame (x right, y down, z forward);
angular velocities in rad/s, in the world frame unless a name says ``camera``.
"""
