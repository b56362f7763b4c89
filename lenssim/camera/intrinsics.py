"""Intrinsic matrix K (OpenCV convention) and its physical meaning.

K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] maps normalized camera coordinates
(x/z, y/z) to pixels; the centre of pixel (0, 0) is at (0, 0), x right, y down.
fx = d / pitch_x, fy = d / pitch_y where d is the lens-to-sensor distance (the focal
length for a pinhole or a lens focused at infinity, the sensor distance z' for a thin
lens focused nearer).
"""

from __future__ import annotations

import numpy as np


def intrinsics_matrix(fx, fy, cx, cy, skew=0.0) -> np.ndarray:
    """K as a 3×3 float64 array. fx, fy, skew in pixels; cx, cy in pixels (OpenCV)."""
    return np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)


def centred_principal_point(width: int, height: int) -> tuple[float, float]:
    """(cx, cy) of an ideally centred sensor: ((W − 1)/2, (H − 1)/2) in OpenCV pixels."""
    return (width - 1) / 2.0, (height - 1) / 2.0
