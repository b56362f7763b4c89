"""Moving objects, by sub-frame accumulation.

Mitsuba 3 has no animated shape transforms, so an object with ``velocity_m_s`` is rendered by
cutting the exposure [open, open + T] into N equal sub-frames (``render.sub_frames``): in
sub-frame k the objects stand where they are at its middle, t_k = open + (k + ½)·T/N, and the
camera's rays take their times inside that sub-frame only (its exact per-ray motion is kept);
the frame is the mean of the N sub-frames (each rendered with spp/N samples, at least 1). The
image of an object moving by L pixels during the exposure is then N copies L/N apart instead
of a continuous smear: its blur's variance is L²·(N² − 1)/(12·N²) against L²/12, converging as
1/N² (tests/motion/test_moving_objects.py). N is in the truth (``exposure.sub_frames``).
Under a rolling shutter the lines' windows differ, so the sub-frames cut the whole frame
window (first opening to last closing) instead: in sub-frame k every ray takes a time in that
slice, and carries light only when the time lies in its own line's window (weighted by
slice / exposure, so the N sub-frames sum to each line's exposure). Each line then sees the
objects at the slices inside its window; only a fraction ≈ (exposure + slice) / window of a
sub-frame's samples count, so such frames are noisier per spp.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def moving(scene) -> list[int]:
    """Indices of the scene's objects that move (``velocity_m_s`` given and not zero)."""
    return [i for i, o in enumerate(scene.objects) if o.get("velocity_m_s") is not None and np.any(o["velocity_m_s"])]


def scene_at(scene, time_s: float):
    """``scene`` with every moving object translated to where it is at ``time_s`` (its
    ``position`` at t = 0 plus velocity·t)."""
    objects = []
    for o in scene.objects:
        v = o.get("velocity_m_s")
        if v is None or not np.any(v):
            objects.append(o)
            continue
        start = np.zeros(3) if o["position"] is None else np.asarray(o["position"], np.float64)
        objects.append(dict(o, position=(start + float(time_s) * np.asarray(v, np.float64)).tolist()))
    return dataclasses.replace(scene, objects=objects)


def sub_frames(scene, camera):
    """[(scene at t_k, camera whose shutter is sub-frame k's slice)] for the N sub-frames
    (``camera``: the camera rendered; the window is the scene's output camera's)."""
    n = int(scene.render.sub_frames)
    shutter = camera.shutter
    out = []
    if shutter.kind == "rolling":
        start, end = shutter.window_s(scene.camera.width, scene.camera.height)
        slice_s = (end - start) / n
        for k in range(n):
            t0 = start + k * slice_s
            sliced = dataclasses.replace(shutter, slice_s=(t0, slice_s))
            out.append((scene_at(scene, t0 + 0.5 * slice_s), dataclasses.replace(camera, shutter=sliced)))
        return out
    slice_s = shutter.exposure_s / n
    for k in range(n):
        start = shutter.open_s + k * slice_s
        sliced = dataclasses.replace(shutter, open_s=start, exposure_s=slice_s)
        out.append((scene_at(scene, start + 0.5 * slice_s), dataclasses.replace(camera, shutter=sliced)))
    return out
