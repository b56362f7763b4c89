"""Shutters: when each pixel of a frame collects light.

``global``   every pixel is open from ``open_s`` for ``exposure_s`` (a CCD with a mechanical or
             global electronic shutter).
``rolling``  the sensor is read line by line in the readout ``direction``: line k (k = 0 the
             first read: the top row for ``top_to_bottom``, the bottom row for
             ``bottom_to_top``, the left column for ``left_to_right``, the right column for
             ``right_to_left``) is open from ``open_s + k·line_delay_s`` for ``exposure_s``
             (a CMOS sensor; Liang, Chang & Chen, "Analysis and compensation of rolling shutter
             effect", IEEE TIP 17(8), 2008). ``readout_s`` = (lines − 1)·line_delay_s is the time
             from the first line's start to the last's.

Times in seconds from the frame's t = 0. Pixels in OpenCV convention (pixel (0, 0)'s centre at
(0, 0)); a pixel's line is its row (vertical readouts) or column (horizontal ones).
"""

from __future__ import annotations

import dataclasses

import numpy as np

KINDS = ("global", "rolling")
DIRECTIONS = ("top_to_bottom", "bottom_to_top", "left_to_right", "right_to_left")


@dataclasses.dataclass(frozen=True)
class Shutter:
    """kind: one of :data:`KINDS`; open_s: the first line's opening (s, ≥ 0); exposure_s: how long
    each line is open (s, > 0); line_delay_s: the rolling shutter's line delay (s, ≥ 0; 0 for
    global); direction: one of :data:`DIRECTIONS`."""

    kind: str
    open_s: float
    exposure_s: float
    line_delay_s: float = 0.0
    direction: str = "top_to_bottom"
    #: (start s, length s): render only the light collected in this part of the frame's window
    #: (a sub-frame of moving objects under a rolling shutter, :mod:`lenssim.motion.objects`)
    slice_s: tuple | None = None

    @property
    def is_rolling(self) -> bool:
        return self.kind == "rolling" and self.line_delay_s > 0

    def lines(self, width: int, height: int) -> int:
        """How many lines the readout has: rows (vertical readouts) or columns."""
        return height if self.direction in ("top_to_bottom", "bottom_to_top") else width

    def line_start_s(self, line):
        """When readout line ``line`` opens (s); array ok."""
        delay = self.line_delay_s if self.kind == "rolling" else 0.0
        return self.open_s + np.asarray(line, np.float64) * delay

    def line_mid_s(self, line):
        """The middle of line ``line``'s exposure (s)."""
        return self.line_start_s(line) + 0.5 * self.exposure_s

    def readout_s(self, width: int, height: int) -> float:
        return (self.lines(width, height) - 1) * (self.line_delay_s if self.kind == "rolling" else 0.0)

    def window_s(self, width: int, height: int) -> tuple[float, float]:
        """(first opening, last closing) of the frame (s)."""
        return self.open_s, self.open_s + self.readout_s(width, height) + self.exposure_s

    def reference_time_s(self, width: int, height: int) -> float:
        """The frame's reference time: the middle of the window (global: mid-exposure; rolling:
        the mid-exposure of the middle line). The truth's camera pose is the pose then."""
        start, end = self.window_s(width, height)
        return 0.5 * (start + end)

    def truth(self, width: int, height: int) -> dict:
        start, end = self.window_s(width, height)
        return {
            "type": self.kind,
            "open_s": self.open_s,
            "exposure_s": self.exposure_s,
            "line_delay_s": self.line_delay_s if self.kind == "rolling" else 0.0,
            "readout_s": self.readout_s(width, height),
            "direction": self.direction,
            "lines": self.lines(width, height),
            "window_s": [start, end],
            "reference_time_s": self.reference_time_s(width, height),
        }
