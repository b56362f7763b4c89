"""Camera models (pinhole, thin lens, orthographic, weak perspective, equirectangular) in OpenCV conventions."""

from __future__ import annotations

from lenssim.camera.model import MODELS, Camera, camera_from_truth

__all__ = ["Camera", "MODELS", "camera_from_truth"]
