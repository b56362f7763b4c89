"""Synthetic calibration datasets: targets, pose sampling, exact truth, OpenCV/COLMAP exports, verification.

Modules: :mod:`targets` (boards), :mod:`poses` (seeded view sampling), :mod:`dataset` (render a
dataset folder), :mod:`export` (dataset.yml, COLMAP), :mod:`verify` (detect, compare,
calibrate), :mod:`dlt` (the 11-parameter DLT), :mod:`rig` (stereo / multi-camera rigs).
Nothing here imports drjit or mitsuba at import time.
"""
