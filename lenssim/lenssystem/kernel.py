"""The lens system inside the ray kernel: one camera ray per film sample, traced through the glass.

Per sample (all Dr.Jit arrays, float32, traced into Mitsuba's rendering kernel):

1. the film sample (u, v) lies on the sensor at x = −(u − cx)·pitch_x, y = −(v − cy)·pitch_y,
   z = z_sensor (:mod:`lenssim.lenssystem.camera`);
2. a point of its exit-pupil box on the sampling plane (:mod:`lenssim.lenssystem.pupil`), the box
   of its radial bin rotated by the sensor point's angle, drawn uniformly from the aperture sample;
3. the wavelength: the ray's own (spectral variants, the first of Mitsuba's wavelengths, the
   others' weight set to 0: "hero" wavelength), or one of the three channel wavelengths chosen
   by the aperture sample (RGB variants: the hero channel h), or the primary (mono);
4. the real trace from the sensor back through every surface (:func:`lenssim.lenssystem.trace.trace`);
5. the weight area·cos⁴θ/(Δz²·G₀) (the film records radiance × relative illumination), 0 for a
   blocked ray; the ray moved to the camera frame in metres;
6. RGB variants (:meth:`KernelLens.ray_all_channels`): the scene ray r of the hero channel
   serves all three channels, weighted by one-sample multiple importance sampling over the
   channel choice (the balance heuristic; Veach 1997, §9.2; the hero-wavelength idea of Wilkie
   et al., "Hero Wavelength Spectral Sampling", EGSR 2014, where a dispersive specular chain
   would leave only the hero). Étendue is conserved through the lens (air on both sides), so
   the density of r in étendue measure, had channel k drawn it, is 1/(A_pixel·A_box·cos⁴θ_k/Δz²)
   at the sensor point x_k and sampling-plane point b_k where r, traced back through the lens
   at channel k's wavelength, lands: no Jacobian is needed. With w_k = A_box·cos⁴θ_k/(Δz²·G₀)
   (step 5's weight of that ray) and v_k = 1 where channel k's back-traced ray passes, lands in
   the sample's own pixel and inside the pupil box of x_k's bin (else 0; v_h = 1), channel j's
   weight is 3·v_j / Σ_k v_k/w_k. Its expectation over the hero choice (1/3 each) is
   ∫ L_j dE over channel j's passing rays, the same as tracing channel j alone (unbiased; the box
   film filter makes "the sample's pixel" the whole measurement), and where the three channels'
   rays land in one pixel it is the same for all three: there one scene ray gives the colour
   noise of an achromatic lens, at the cost of two more traces through the lens (no extra scene
   rays). A channel whose ray lands in another pixel counts 0 here (its light is that pixel's,
   and a Mitsuba sensor cannot splat there), so the gain shrinks as pixels shrink below the
   lens's chromatic blur: per-channel variance over the achromatic lens's, dispersive double
   Gauss at f/4, ≈ 1.14× at 250 µm pixels, 1.5× at 60 µm, 2.2× at 25 µm, 3.7× at 10 µm, 6.3× at
   4 µm, against ≈ 9× at every pitch for one channel per ray with weight 3 (``ray``).
   A lens without dispersion (every medium's index the same in the three channels) traces one
   ray and gives it to all three channels with its weight w.

Kernel inputs that change per frame (sensor position, stop radius, pupil boxes, G₀) are opaque
Dr.Jit variables, so refocusing, stopping down and moving the camera compile no new kernel; the
surfaces' shapes and glasses are literals (a new lens compiles once).
"""

from __future__ import annotations

import numpy as np

from lenssim.lenssystem import pupil
from lenssim.lenssystem.trace import normal, refract, trace, trace_surfaces, unit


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
        #: every channel sees the same indices (no dispersive medium): one ray is every channel's
        self.achromatic = all(len(set(n)) == 1 for n in zip(*self.channel_indices, strict=True))
        # n_from / n_to of each surface, traced from the sensor (n after → n before), per channel
        self.channel_etas = [[n[i + 1] / n[i] for i in range(len(self.surfaces))] for n in self.channel_indices]
        # n_from / n_to traced from the object side (n before → n after), per channel
        self.channel_etas_forward = [[n[i] / n[i + 1] for i in range(len(self.surfaces))] for n in self.channel_indices]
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
        return self._by_channel(self.channel_indices, channel)

    def etas_for(self, channel, forward: bool = False):
        """Per-surface index ratios of the backward (or ``forward``: object side first) trace by
        channel (RGB), None otherwise."""
        if channel is None:
            return None
        return self._by_channel(self.channel_etas_forward if forward else self.channel_etas, channel)

    def _by_channel(self, per_channel, channel):
        """Per-ray values of the per-channel lists ``per_channel`` (R, G, B) for a channel array."""
        xp = self.xp
        r, g, b = per_channel
        return [
            er if er == eg == eb else xp.where(channel == 0, er, xp.where(channel == 1, eg, eb))
            for er, eg, eb in zip(r, g, b, strict=True)
        ]

    def _sensor_point(self, position_sample):
        """(u, v, sx, sy): the film sample in pixels and on the sensor (mm, lens frame)."""
        u = position_sample[0] * self.width - 0.5
        v = position_sample[1] * self.height - 0.5
        return u, v, -(u - self.cx) * self.pitch_mm[0], -(v - self.cy) * self.pitch_mm[1]

    def _pupil_box(self, sx, sy):
        """(cos φ, sin φ, (x0, x1, y0, y1)): the sensor point's angle and its radial bin's box on
        the sampling plane (mm, in the frame rotated by φ)."""
        xp = self.xp
        dr, mod = xp.dr, xp.mod
        r = xp.sqrt(sx * sx + sy * sy)
        has_r = r > 1e-12
        inv_r = 1.0 / xp.where(has_r, r, 1.0)
        cos_phi = xp.where(has_r, sx * inv_r, 1.0)
        sin_phi = xp.where(has_r, sy * inv_r, 0.0)
        index = mod.UInt32(xp.minimum(r * self.bin_scale, pupil.BINS - 1.0))
        box = tuple(dr.gather(mod.Float, self.bounds, index * 4 + k) for k in range(4))
        return cos_phi, sin_phi, box

    def _weight(self, box, cos_theta):
        """Step 5's weight A_box·cos⁴θ/(Δz²·G₀) of a ray at angle θ to the axis at the sensor."""
        x0, x1, y0, y1 = box
        dz = self.z_plane - self.sensor_z
        cos2 = cos_theta * cos_theta
        return (x1 - x0) * (y1 - y0) * cos2 * cos2 * self.inv_g0 / (dz * dz)

    def _trace_from_sensor(self, position_sample, aperture_sample, channel, wavelength_nm):
        """The backward trace of step 1–5 in the lens frame: (u, v, point, direction, weight) with
        point, direction the ray leaving the first surface towards the object (mm), weight 0
        if blocked."""
        xp = self.xp
        u, v, sx, sy = self._sensor_point(position_sample)
        cos_phi, sin_phi, box = self._pupil_box(sx, sy)
        x0, x1, y0, y1 = box
        bx = x0 + (x1 - x0) * aperture_sample[0]
        by = y0 + (y1 - y0) * aperture_sample[1]
        px = cos_phi * bx - sin_phi * by
        py = sin_phi * bx + cos_phi * by
        dz = self.z_plane - self.sensor_z
        direction = unit(xp, (px - sx, py - sy, dz + 0.0 * px))
        weight = self._weight(box, direction[2])
        origin = (sx, sy, self.sensor_z + 0.0 * sx)
        point, out, alive = trace(
            xp,
            self.surfaces,
            origin,
            direction,
            self.indices_for(channel, wavelength_nm),
            backward=True,
            stop_radius=self.stop_radius,
            blades=self.blades,
            rotation_rad=self.rotation,
            alive=weight > 0.0,
            etas=self.etas_for(channel),
        )
        return u, v, point, out, xp.where(alive, weight, 0.0)

    def _camera_ray(self, point, direction, weight):
        """(origin, direction) in the camera frame (m) of a lens-frame ray leaving the first surface."""
        xp = self.xp
        alive = weight > 0.0
        ox, oy, oz = point
        dx, dy, dz = direction
        origin_cam = (ox * 1e-3, oy * 1e-3, (self.ep_z - oz) * 1e-3)
        return origin_cam, (xp.where(alive, dx, 0.0), xp.where(alive, dy, 0.0), xp.where(alive, -dz, 1.0))

    def ray(self, position_sample, aperture_sample, mode: str, wavelength_nm=None):
        """(origin, direction, weight, channel): camera-frame ray (m), the radiometric weight
        (0 if blocked) and, for ``mode == "rgb"``, the channel (0, 1, 2) it was traced for
        (the hero channel, drawn from the aperture sample's x)."""
        aperture_sample, channel = self._hero_channel(aperture_sample, mode)
        _, _, point, direction, weight = self._trace_from_sensor(
            position_sample, aperture_sample, channel, wavelength_nm
        )
        origin_cam, direction_cam = self._camera_ray(point, direction, weight)
        return origin_cam, direction_cam, weight, channel

    def _hero_channel(self, aperture_sample, mode):
        """(aperture sample, channel): RGB draws the channel from the first third, second or
        last third of the sample's x and rescales x to [0, 1); other modes keep it (None)."""
        if mode != "rgb":
            return aperture_sample, None
        scaled = aperture_sample[0] * 3.0
        channel = self.xp.minimum(self.xp.floor(scaled), 2.0)
        return (scaled - channel, aperture_sample[1]), channel

    def ray_all_channels(self, position_sample, aperture_sample):
        """(origin, direction, (w_R, w_G, w_B)): the hero channel's camera-frame ray (m) and each
        channel's weight by multiple importance sampling over the channel choice (module
        docstring, step 6); all 0 for a blocked hero ray."""
        xp = self.xp
        if self.achromatic:  # the same ray at every wavelength: weight w for all three channels
            _, _, point, direction, weight = self._trace_from_sensor(position_sample, aperture_sample, None, None)
            origin_cam, direction_cam = self._camera_ray(point, direction, weight)
            return origin_cam, direction_cam, (weight, weight, weight)
        aperture_sample, hero = self._hero_channel(aperture_sample, "rgb")
        u, v, point, direction, weight = self._trace_from_sensor(position_sample, aperture_sample, hero, None)
        alive = weight > 0.0
        column, row = xp.floor(u + 0.5), xp.floor(v + 0.5)
        inv_weight = 1.0 / xp.where(alive, weight, 1.0)
        # offsets 1, 2: channels h + 1, h + 2 (mod 3); their 1/w_k where they count (v_k = 1), else 0
        inv_others = []
        for offset in (1.0, 2.0):
            channel = hero + offset
            channel = xp.where(channel >= 3.0, channel - 3.0, channel)
            inv_others.append(self._inverse_weight_at(point, direction, channel, column, row, alive))
        total = inv_weight + inv_others[0] + inv_others[1]
        scale = xp.where(alive, 3.0 / total, 0.0)
        by_offset = (
            scale,
            scale * xp.where(inv_others[0] > 0.0, 1.0, 0.0),
            scale * xp.where(inv_others[1] > 0.0, 1.0, 0.0),
        )
        # channel c is offset (c − h) mod 3
        weights = []
        for c in (0.0, 1.0, 2.0):
            offset = c - hero
            offset = xp.where(offset < 0.0, offset + 3.0, offset)
            weights.append(xp.where(offset == 0.0, by_offset[0], xp.where(offset == 1.0, by_offset[1], by_offset[2])))
        origin_cam, direction_cam = self._camera_ray(point, direction, weight)
        return origin_cam, direction_cam, tuple(weights)

    def _inverse_weight_at(self, point, direction, channel, column, row, alive):
        """1/w_k of the scene ray (``point`` on the first surface, ``direction`` towards the object,
        lens frame, mm) traced back into the lens at ``channel``'s wavelength: where it lands on the
        sensor in pixel (``column``, ``row``) with its sampling-plane point inside that sensor
        point's pupil box, else 0."""
        xp = self.xp
        indices = self.indices_for(channel)
        etas = self.etas_for(channel, forward=True)
        first = self.surfaces[0]
        inward = (-direction[0], -direction[1], -direction[2])
        # the first surface: the hero left it at ``point`` (inside its semi-diameter and stop)
        inside, ok = refract(xp, inward, normal(xp, first, point), indices[0], indices[1], etas[0])
        q, e, passed = trace(
            xp,
            self.surfaces[1:],
            point,
            inside,
            indices[1:],
            backward=False,
            stop_radius=self.stop_radius,
            blades=self.blades,
            rotation_rad=self.rotation,
            alive=alive & ok,
            etas=etas[1:],
        )
        towards_sensor = e[2] > 1e-6
        ez = xp.where(towards_sensor, e[2], 1.0)
        t_sensor = (self.sensor_z - q[2]) / ez
        sx, sy = q[0] + t_sensor * e[0], q[1] + t_sensor * e[1]
        t_plane = (self.z_plane - q[2]) / ez
        px, py = q[0] + t_plane * e[0], q[1] + t_plane * e[1]
        u = self.cx - sx / self.pitch_mm[0]
        v = self.cy - sy / self.pitch_mm[1]
        same_pixel = (xp.floor(u + 0.5) == column) & (xp.floor(v + 0.5) == row)
        cos_phi, sin_phi, box = self._pupil_box(sx, sy)
        x0, x1, y0, y1 = box
        bx = cos_phi * px + sin_phi * py
        by = -sin_phi * px + cos_phi * py
        in_box = (bx >= x0) & (bx <= x1) & (by >= y0) & (by <= y1)
        # the sensor-side line's angle to the axis: e is a unit vector
        weight = self._weight(box, e[2])
        counts = passed & towards_sensor & same_pixel & in_box & (weight > 0.0)
        return xp.where(counts, 1.0 / xp.where(counts, weight, 1.0), 0.0)


def kernel_mode(variant: str) -> str:
    """ "spectral", "rgb" or "mono" for a Mitsuba variant name."""
    if "spectral" in variant:
        return "spectral"
    return "mono" if "mono" in variant else "rgb"


__all__ = ["KernelLens", "kernel_mode"]
