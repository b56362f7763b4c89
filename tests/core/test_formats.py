"""lenssim.formats: one convention per file kind, whoever writes it."""

import numpy as np

from lenssim.base import exr
from lenssim.frame.pipeline import write_outputs
from lenssim.frame.result import FrameResult


def test_electrons_are_one_plane_or_three_named_ones_in_every_writer(tmp_path):
    mono = np.arange(12, dtype=np.float32).reshape(3, 4)
    colour = np.stack([mono, 2 * mono, 3 * mono], axis=-1)
    assert list(exr.electrons_channels(mono)) == ["electrons"]
    assert list(exr.electrons_channels(colour)) == ["electrons.R", "electrons.G", "electrons.B"]
    # the sensor's own EXR and a rendered frame's EXR carry the same planes, unaveraged
    exr.write_electrons_exr(tmp_path / "sensor.exr", colour)
    frame = FrameResult(
        image=np.zeros((3, 4, 3), np.float32),
        truth={
            "camera": {
                "K": np.eye(3).tolist(),
                "R": np.eye(3).tolist(),
                "t": [0.0, 0.0, 0.0],
                "P": np.eye(3, 4).tolist(),
                "model": "pinhole",
            }
        },
        electrons=colour,
    )
    write_outputs(frame, tmp_path, "frame")
    for name in ("sensor.exr", "frame.exr"):
        channels, _ = exr.read_exr(tmp_path / name)  # OpenEXR groups the layer electrons.R/G/B back into one
        np.testing.assert_array_equal(channels["electrons"], colour)
