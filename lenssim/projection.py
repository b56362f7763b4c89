"""The 2D truth: where world points land in a rendered image, through the camera and the lens model
its truth records (``lenssim.project``)."""

from __future__ import annotations

import numpy as np

from lenssim.camera.model import Camera, camera_from_truth
from lenssim.lens.config import lens_from_truth
from lenssim.lens.warp import project_points


def project_truth(points_world, truth, channel=None) -> np.ndarray:
    """Pixel positions (N, 2), OpenCV convention, of world points (N, 3) in metres.

    ``truth`` is a render's ground-truth dict (the ``.json``), its ``camera`` block, or a
    :class:`Camera`. When the truth carries a lens model, the positions include its
    distortion (and, for ``channel`` = 0/1/2 or "R"/"G"/"B", that channel's lateral
    chromatic aberration); otherwise they are the ideal projection ``P·X``.
    """
    if isinstance(truth, Camera):
        return truth.project(points_world)
    camera = camera_from_truth(truth)
    lens_truth = truth.get("lens") if isinstance(truth, dict) else None
    if lens_truth:
        lens = lens_from_truth(lens_truth)
        index = _channel_index(channel)
        return project_points(camera.to_camera(points_world), camera.K, (camera.width, camera.height), lens, index)
    return camera.project(points_world)


def _channel_index(channel) -> int:
    """0/1/2 or "R"/"G"/"B" → channel index; None → green (1), the reference channel."""
    if channel is None:
        return 1
    if isinstance(channel, str):
        return "RGB".index(channel.upper())
    return int(channel)
