"""The lens system inside the ray kernel: one camera ray per film sample, traced through the glass.

Per sample (all Dr.Jit arrays, float32, traced into Mitsuba's rendering kernel):

1. the film sample (u, v) lies on the sensor at x = −(u − cx)·pitch_x, y = −(v − cy)·pitch_y,
   z = z_sensor (:mod:`lenssim.lenssystem.camera`);
2. a point of its exit-pupil box on the sampling plane (:mod:`lenssim.lenssystem.pupil`), the box
   of its radial bin rotated by the sensor point's angle, drawn uniformly from the aperture sample;
3. the wavelength: the ray's own (spectral variants, the first of Mitsuba's wavelengths, the
   others' weight set to 0: "hero" wavelength), or one of the three channel wavelengths chosen
   by the aperture sample (RGB variants; the chosen channel's weight is 3, the others' 0, an
   unbiased estimate of each channel traced at its own wavelength), or the primary (mono);
4. the real trace from the sensor back through every surface (:func:`lenssim.lenssystem.trace.trace`);
5. the weight area·cos⁴θ/(Δz²·G₀) (the film records radiance × relative illumination), 0 for a
   blocked ray; the ray moved to the camera frame in metres.

Kernel inputs that change per frame (sensor position, stop radius, pupil boxes, G₀) are opaque
Dr.Jit variables, so refocusing, stopping down and moving the camera compile no new kernel; the
surfaces' shapes and glasses are literals (a new lens compiles once).
"""

from __future__ import annotations

import numpy as np

from lenssim.lenssystem import pupil
from lenssim.lenssystem.trace import trace, trace_surfaces, unit


class KernelLens:
    """The kernel's view of a :class:`lenssim.lenssystem.camera.LensSystemCamera` (host side)."""

    def __init__(self, lens, width: int, height: int, K, pitch_m, xp):
        dr, mod = xp.dr, xp.mod
        self.xp = xp
        self.lens = lens
        self.surfaces = trace_surfaces(lens.prescription)
        self.media = lens.prescription.media()
        self.channel_indices = [[float(m.index(w)) for m in self.media] for w in lens.wavelengths_nm]
        self.primary_indices = self.channel_indices[1]
        # n_from / n_to of each surface, traced from the sensor (n after → n before), per channel
        self.channel_etas = [[n[i + 1] / n[i] for i in range(len(self.surfaces))] for n in self.channel_indices]
        self.blades = int(lens.blades)
        self.rotation = float(lens.rotation_rad)
        self.z_plane = float(pupil.sampling_plane_z(lens.prescription))
        self.ep_z = float(lens.entrance_pupil_z_mm)
        self.width, self.height = int(width), int(height)
        self.pitch_mm = (float(pitch_m[0]) * 1e3, float(pitch_m[1]) * 1e3)
        self.cx, self.cy = float(K[0, 2]), float(K[1, 2])

        def opaque(value):
            v = mod.Float(value)
            dr.make_opaque(v)
            return v

        self.sensor_z = opaque(lens.sensor_z_mm)
        self.stop_radius = opaque(lens.stop_radius_mm)
        self.inv_g0 = opaque(1.0 / lens.axial_factor_sr)
        self.bin_scale = opaque(pupil.BINS / lens.film_radius_mm)
        self.bounds = opaque(np.asarray(lens.pupil_bounds_mm, np.float32).ravel())

    def indices_for(self, channel=None, wavelength_nm=None):
        """Per-medium indices: per ray from its wavelength (spectral), by channel (RGB), or the primary."""
        xp = self.xp
        if wavelength_nm is not None:
            return [m.index(wavelength_nm, xp) if m.kind != "air" else 1.0 for m in self.media]
        if channel is None:
            return self.primary_indices
        r, g, b = self.channel_indices
        return [nr if nr == ng == nb else xp.where(channel == 0, nr, xp.where(channel == 1, ng, nb))
                for nr, ng, nb in zip(r, g, b)]

    def etas_for(self, channel):
        """Per-surface index ratios of the backward trace by channel (RGB), None otherwise."""
        if channel is None:
            return None
        xp = self.xp
        r, g, b = self.channel_etas
        return [er if er == eg == eb else xp.where(channel == 0, er, xp.where(channel == 1, eg, eb))
                for er, eg, eb in zip(r, g, b)]

    def ray(self, position_sample, aperture_sample, mode: str, wavelength_nm=None):
        """(origin, direction, weight, channel): camera-frame ray (m), the radiometric weight
        (0 if blocked) and, for ``mode == "rgb"``, the channel (0, 1, 2) it was traced for."""
        xp = self.xp
        dr, mod = xp.dr, xp.mod
        u = position_sample[0] * self.width - 0.5
        v = position_sample[1] * self.height - 0.5
        sx = -(u - self.cx) * self.pitch_mm[0]
        sy = -(v - self.cy) * self.pitch_mm[1]
        r = xp.sqrt(sx * sx + sy * sy)
        has_r = r > 1e-12
        inv_r = 1.0 / xp.where(has_r, r, 1.0)
        cos_phi = xp.where(has_r, sx * inv_r, 1.0)
        sin_phi = xp.where(has_r, sy * inv_r, 0.0)
        index = mod.UInt32(xp.minimum(r * self.bin_scale, pupil.BINS - 1.0))
        x0 = dr.gather(mod.Float, self.bounds, index * 4)
        x1 = dr.gather(mod.Float, self.bounds, index * 4 + 1)
        y0 = dr.gather(mod.Float, self.bounds, index * 4 + 2)
        y1 = dr.gather(mod.Float, self.bounds, index * 4 + 3)
        ax, ay = aperture_sample[0], aperture_sample[1]
        channel = None
        if mode == "rgb":
            scaled = ax * 3.0
            channel = xp.minimum(xp.floor(scaled), 2.0)
            ax = scaled - channel
        bx = x0 + (x1 - x0) * ax
        by = y0 + (y1 - y0) * ay
        px = cos_phi * bx - sin_phi * by
        py = sin_phi * bx + cos_phi * by
        dz = self.z_plane - self.sensor_z
        direction = unit(xp, (px - sx, py - sy, dz + 0.0 * px))
        cos_theta = -direction[2]
        cos2 = cos_theta * cos_theta
        weight = (x1 - x0) * (y1 - y0) * cos2 * cos2 * self.inv_g0 / (dz * dz)
        indices = self.indices_for(channel, wavelength_nm)
        origin = (sx, sy, self.sensor_z + 0.0 * sx)
        (ox, oy, oz), (dx, dy, dzo), alive = trace(xp, self.surfaces, origin, direction, indices, backward=True,
                                                   stop_radius=self.stop_radius, blades=self.blades,
                                                   rotation_rad=self.rotation, alive=weight > 0.0,
                                                   etas=self.etas_for(channel))
        weight = xp.where(alive, weight, 0.0)
        origin_cam = (ox * 1e-3, oy * 1e-3, (self.ep_z - oz) * 1e-3)
        direction_cam = (xp.where(alive, dx, 0.0), xp.where(alive, dy, 0.0), xp.where(alive, -dzo, 1.0))
        return origin_cam, direction_cam, weight, channel


def kernel_mode(variant: str) -> str:
    """"spectral", "rgb" or "mono" for a Mitsuba variant name."""
    if "spectral" in variant:
        return "spectral"
    return "mono" if "mono" in variant else "rgb"


__all__ = ["KernelLens", "kernel_mode"]
