"""Image points of camera-frame points through a lens system, per channel: the chief ray's hit
and the centroid of the spot (what ``lenssim.project`` gives for ``camera.model = "lens"``).

- chief_px: where the real ray through the centre of the stop meets the focused sensor
  (:mod:`lenssim.lenssystem.chief`); sharp, and what the OpenCV fit of the truth is fitted to.
- centroid_px: the flux-weighted mean of the hits of the rays from the point that pass the lens
  (:mod:`lenssim.lenssystem.spot`): where the point's (blurred) image is centred, coma, defocus
  and vignetting included; a rendered point's image centroid, and what a corner detector finds
  (the saddle of a bilinear corner blurred by any spot sits at the spot's centroid).

Both in pixels (OpenCV: pixel (0, 0) centre at (0, 0)), mapped from the sensor with the camera's
principal point and pixel pitch (:func:`lenssim.lenssystem.chief.sensor_to_pixel`). NaN rows:
points behind or inside the lens, or whose chief ray is blocked (both), or whose spot is empty.
"""

from __future__ import annotations

import numpy as np

from lenssim.lenssystem import spot
from lenssim.lenssystem.chief import chief_rays, sensor_to_pixel

CHANNELS = ("R", "G", "B")


def lens_points_mm(lens, points_camera_m) -> np.ndarray:
    """(N, 3) lens-frame points (mm) of camera-frame points (m): x, y scaled, z = z_EP − Z
    (:mod:`lenssim.lenssystem.camera`); points with Z ≤ 0 (behind the camera centre) become NaN."""
    p = np.asarray(points_camera_m, np.float64).reshape(-1, 3)
    out = np.column_stack([p[:, 0] * 1e3, p[:, 1] * 1e3, lens.entrance_pupil_z_mm - p[:, 2] * 1e3])
    out[~(p[:, 2] > 0)] = np.nan
    return out


def image_points(
    lens, points_camera_m, principal_point, pitch_m, channels=CHANNELS, spots: bool = True, spot_grid: int | None = None
) -> dict:
    """``{channel: {"wavelength_nm", "chief_px" (N, 2), "centroid_px" (N, 2)}}`` for the named
    channels (R, G, B: ``lens.wavelengths_nm`` in that order); ``spots=False`` leaves the
    centroids out (the chief rays alone are about 50× faster)."""

    pts = lens_points_mm(lens, points_camera_m)
    out = {}
    for name in channels:
        w = lens.wavelengths_nm[CHANNELS.index(name)]
        chief = chief_rays(lens, w, pts)
        entry = {"wavelength_nm": float(w), "chief_px": sensor_to_pixel(chief.sensor_mm, principal_point, pitch_m)}
        if spots:
            centroid, _ = spot.spot_centroids(lens, w, pts, chief=chief, grid=spot_grid or spot.GRID)
            entry["centroid_px"] = sensor_to_pixel(centroid, principal_point, pitch_m)
        out[name] = entry
    return out
