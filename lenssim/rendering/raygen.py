"""The Mitsuba sensor that generates lenssim's camera rays (every camera model).

Mitsuba's own ``perspective`` cannot do fx ≠ fy or skew and its ``thinlens`` has no
principal-point offset, so lenssim's sensor is written in Python (``mi.Sensor``
subclass); in the JIT variants it is traced into the rendering kernel (DESIGN.md).

Pixel convention: Mitsuba hands ``sample_ray`` a position sample in [0, 1)² over the film;
film pixel i covers [i, i + 1), so the OpenCV pixel coordinate is
``u = x·W − 0.5, v = y·H − 0.5`` (the centre of pixel (0, 0) at (0, 0)).

Rays are built in OpenCV's camera frame and moved to the world by ``world_from_camera``:

- pinhole: origin 0, direction K⁻¹·(u, v, 1) = (x_n, y_n, 1). A finite pinhole (opening of
  diameter d > 0, :attr:`Camera.pinhole_diameter_m`): the pixel's film point lies behind the
  opening at −z'·(x_n, y_n, 1); a ray leaves a uniform point a of the opening's disk (z = 0,
  Mitsuba's aperture sample, as the thin lens) along a − film ∝ (x_n + a_x/z', y_n + a_y/z', 1),
  so a point at depth z spreads over a disk of d·(1 + z'/z). The radius and a/z' are kernel
  inputs (a new d compiles nothing); d = 0 takes the ideal pinhole's code unchanged.
- thin lens: the chief ray through the lens centre meets the focus plane z = z_f at
  z_f·K⁻¹·(u, v, 1); a ray leaves a point L of the aperture (disk or regular N-gon of
  circumradius A/2 in the plane z = 0) towards that point. Every ray from one sensor
  point converges on the focus plane, which is the thin-lens law with K built from z'.
- orthographic / weak perspective: origin (X, Y, 0) with (u, v) = A·(X, Y) + (cx, cy),
  direction +z.
- equirectangular: origin 0; the film sample (x, y) ∈ [0, 1)² is a longitude
  lon = lon_lo + x·(lon_hi − lon_lo) and a latitude lat = lat_hi − y·(lat_hi − lat_lo), the
  direction (cos lat·sin lon, −sin lat, cos lat·cos lon) (:mod:`lenssim.camera.equirectangular`,
  the same map in float64); the window is a kernel input.

The sample weight is 1: the film records scene radiance (W·m⁻²·sr⁻¹); the camera
equation (irradiance, exposure) is the sensor model's job, vignetting the lens passes'.

All camera numbers are held as opaque Dr.Jit variables so a new pose or new intrinsics
only update kernel inputs: no reload and no recompilation.
"""

from __future__ import annotations

import math
from typing import Any

import drjit as dr
import mitsuba as mi
import numpy as np

from lenssim.lens import warp
from lenssim.lens.distortion import distorted_from_rays
from lenssim.lens.vignetting import vignetting_factor
from lenssim.lens.xp import dr_math
from lenssim.lenssystem.kernel import KernelLens, kernel_mode
from lenssim.motion.trajectory import ConstantVelocity, pose_table

PLUGIN_NAME = "lenssim_camera"

_MODEL_CODES = {"pinhole": 0, "thinlens": 1, "orthographic": 2, "weak_perspective": 2, "lens": 3, "equirectangular": 4}


def _opaque_float(value: float):
    v = mi.Float(float(value))
    if dr.is_jit_v(v):
        dr.make_opaque(v)
    return v


def _opaque_array(values):
    """A flat float32 kernel input (row-major) of a numpy array."""
    v = mi.Float(np.ascontiguousarray(values, np.float32).ravel())
    if dr.is_jit_v(v):
        dr.make_opaque(v)
    return v


#: Poses in a moving camera's table over the frame's window (a fixed size: one kernel).
POSE_TABLE = 1024


class _LenssimSensorMethods:
    """Mitsuba sensor honouring a full OpenCV K, thin-lens apertures and affine models.

    The methods live in this mixin; :func:`sensor_class` combines it with the ``mi.Sensor`` of
    the active variant (each variant has its own ``mi.Sensor`` class).
    """

    def __init__(self, props):
        type(self)._mitsuba_base.__init__(self, props)
        size = self.film().size()
        self.width, self.height = int(size[0]), int(size[1])
        self.model_code = 0
        self.blades = 0
        self.set_intrinsics(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1]]))
        self.set_pose(np.eye(3), np.zeros(3))
        self.set_sphere_window((-math.pi, math.pi), (-0.5 * math.pi, 0.5 * math.pi))
        self.lens_radius = _opaque_float(0.0)
        self.focus_distance = _opaque_float(1.0)
        self.pinhole = None  # a finite pinhole: (radius m, 1/z' per m), kernel inputs; None: ideal
        self.aperture_rotation = _opaque_float(0.0)
        self.lens_rays = None
        self.stop = None
        self.lens_system = None
        #: RGB lens systems: weight the hero channel's ray for all three channels (KernelLens.ray_all_channels);
        #: False draws one channel per ray with weight 3 (the former kernel, kept for benchmarks)
        self.lens_all_channels = True
        self.motion = None
        self.readout = None

    # -- configuration (host side) -------------------------------------------------------
    def set_intrinsics(self, K, affine_scale=None) -> None:
        """K (3×3, OpenCV pixels). For affine models ``affine_scale`` = (mx, my) px/m."""
        K = np.asarray(K, np.float64)
        fx, fy, skew, cx, cy = K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]
        if affine_scale is not None:
            mx, my = affine_scale
            skew = skew * (mx / fx) if fx else 0.0
            fx, fy = mx, my
        # Pixel → camera: y = (v − cy)/fy ; x = (u − cx − s·y)/fx  (works for both kinds).
        self.inv_fx = _opaque_float(1.0 / fx)
        self.inv_fy = _opaque_float(1.0 / fy)
        self.skew = _opaque_float(skew)
        self.cx = _opaque_float(cx)
        self.cy = _opaque_float(cy)

    def set_sphere_window(self, lon_range, lat_range) -> None:
        """The equirectangular camera's window, (lo, hi) radians each: kept as lon_lo, the
        longitude span, lat_hi and the latitude span (kernel inputs)."""
        self.lon_lo = _opaque_float(lon_range[0])
        self.lon_span = _opaque_float(lon_range[1] - lon_range[0])
        self.lat_hi = _opaque_float(lat_range[1])
        self.lat_span = _opaque_float(lat_range[1] - lat_range[0])

    def set_pose(self, rotation, translation) -> None:
        """Pose as OpenCV world → camera (R, t); stored as camera → world for ray generation."""
        r = np.asarray(rotation, np.float64)
        t = np.asarray(translation, np.float64)
        world_rot = r.T
        centre = -r.T @ t
        self.world_rot = mi.Matrix3f(world_rot.astype(np.float32).tolist())
        self.centre = mi.Point3f(*[float(c) for c in centre])
        if dr.is_jit_v(mi.Float):
            dr.make_opaque(self.world_rot, self.centre)

    def set_lens_rays(self, lens=None, channel: int = 1, camera=None, size=None) -> None:
        """Ray-space lens mode: trace each sample along the lens's inverse model (distortion,
        lateral CA of ``channel``) and weight it by the vignetting, instead of warping an ideal
        image afterwards. ``lens=None`` switches it off. The lens coefficients and K are baked
        into the kernel (a new lens or K compiles once); the pose stays a kernel input.
        ``size`` (width, height): the frame the lens model's radius is normalised by (Lensfun's
        models), when ``camera`` renders more than the frame (a margin around it); default
        ``camera``'s own.
        """
        if lens is None:
            self.lens_rays = None
            return

        variant = mi.variant()
        assert variant is not None  # a sensor plugin exists only under a Mitsuba variant
        backend = "cuda" if variant.startswith("cuda") else "llvm"
        self.lens_rays = {
            "lens": lens,
            "channel": int(channel),
            "K": np.asarray(camera.K, np.float64),
            "size": tuple(size) if size is not None else (camera.width, camera.height),
            "xp": dr_math(backend),
            "aperture_radius": camera.lens_radius_m or None,
            "object_distance": camera.focus_distance_m or math.inf,
        }

    def set_stop(self, stop_radius_m=None, stop_distance_m=None) -> None:
        """Mechanical vignetting, exactly: a circular stop of radius ``stop_radius_m`` at
        ``stop_distance_m`` in front of the thin lens (object side). A ray from lens point L
        towards its focus-plane point F crosses the stop plane at L + (F − L)·d/F_z; rays
        outside the stop carry no radiance (cat's-eye bokeh off-axis). None switches it off."""
        if stop_radius_m is None:
            self.stop = None
            return
        self.stop = (_opaque_float(float(stop_radius_m) ** 2), _opaque_float(float(stop_distance_m)))

    def set_lens_system(self, camera) -> None:
        """The real lens of ``camera.model == "lens"`` (:mod:`lenssim.lenssystem.kernel`), or None."""
        if camera.lens_system is None:
            self.lens_system = None
            return
        import types

        variant = mi.variant()
        assert variant is not None  # a sensor plugin exists only under a Mitsuba variant
        xp = dr_math("cuda" if variant.startswith("cuda") else "llvm")
        xp.mod = types.SimpleNamespace(Float=mi.Float, UInt32=mi.UInt32)
        self.lens_system = KernelLens(
            camera.lens_system, camera.width, camera.height, camera.K, camera.pixel_pitch_m, xp
        )
        self.lens_mode = kernel_mode(variant)

    def set_readout(self, readout, camera) -> None:
        """A rolling shutter reading another camera's rows (``readout`` = (distortion or None for
        none, K, size) of the output camera; the rendered ``camera`` is the warp's ideal one): each ray's line is
        its ideal pixel carried through the distortion onto the output
        (:func:`lenssim.lens.distortion.distorted_normalized_from_normalized`). None: the
        rendered camera's own rows."""
        if readout is None or self.motion is None:
            self.readout = None
            return
        dist, K_out, size_out = readout
        K_out = np.asarray(K_out, np.float64)
        self.readout = {"dist": dist, "K": K_out, "size": tuple(int(v) for v in size_out)}
        self.set_motion(camera, size=self.readout["size"])

    def _readout_line(self, position_sample, direction):
        """The output pixel row or column (continuous) of each ray's ideal pixel."""

        ro = self.readout
        xp = dr_math("cuda" if mi.variant().startswith("cuda") else "llvm")
        u = position_sample.x * self.width - 0.5
        v = position_sample.y * self.height - 0.5
        y = (v - self.cy) * self.inv_fy
        x = (u - self.cx - self.skew * y) * self.inv_fx
        if ro["dist"] is None:  # the output camera has no distortion: the ideal pixel is its own
            xd, yd = x, y
        else:  # the ideal ray (x, y, 1) through the output camera's model
            xd, yd = distorted_from_rays(x, y, 1.0 + 0.0 * x, ro["dist"], ro["K"], ro["size"], xp)
        K = [[float(v) for v in row] for row in ro["K"]]  # Python floats: numpy scalars would take over
        v_out = K[1][1] * yd + K[1][2]
        u_out = K[0][0] * xd + K[0][1] * yd + K[0][2]
        w, h = ro["size"]
        if direction in ("top_to_bottom", "bottom_to_top"):
            row = dr.clip(dr.floor(v_out + 0.5), 0.0, h - 1.0)
            return row if direction == "top_to_bottom" else (h - 1) - row
        col = dr.clip(dr.floor(u_out + 0.5), 0.0, w - 1.0)
        return col if direction == "left_to_right" else (w - 1) - col

    def set_motion(self, camera, size=None) -> None:
        """A moving camera (``camera.motion`` with ``camera.shutter``): each ray's pose at its own
        time. Mitsuba hands ``sample_ray`` a time u in [0, 1) (the sensor is made with
        shutter_open 0, shutter_close 1, see :func:`make_sensor`); the ray's readout line k (its
        pixel's row or column, in the shutter's direction) makes it t = open + k·line_delay +
        u·exposure, and the pose is interpolated at t from a table of :data:`POSE_TABLE`
        poses over the frame's window (positions linearly, rotations by normalised lerp; kernel inputs,
        so a new trajectory or shutter compiles no kernel). A static camera (no motion, or zero
        velocity) keeps its one pose and takes no time sample."""
        motion, shutter = camera.motion, camera.shutter
        if not is_moving(camera):
            self.motion = None
            return

        if motion is None:  # a still camera timing its rays for a sub-frame slice
            motion = ConstantVelocity(camera.rotation.T, camera.centre, np.zeros(3), np.zeros(3))

        width, height = size if size is not None else (camera.width, camera.height)
        start, end = shutter.window_s(width, height)
        _, quaternions, centres = pose_table(motion, start, end, POSE_TABLE)
        scale = (POSE_TABLE - 1) / (end - start)
        self.motion = {
            "q": _opaque_array(quaternions),
            "c": _opaque_array(centres),
            "t0": _opaque_float(start),
            # times in the kernel count from the window's start (float32 holds a late frame's
            # absolute time only to its ulp: 61 µs at 1000 s, more than a line delay)
            "scale": _opaque_float(scale),
            "open_rel": _opaque_float(shutter.open_s - start),
            "exposure": _opaque_float(shutter.exposure_s),
            "delay": _opaque_float(shutter.line_delay_s if shutter.kind == "rolling" else 0.0),
            "direction": shutter.direction,
        }
        if shutter.slice_s is not None:  # a sub-frame: rays timed in the slice, lit inside their line
            self.motion["slice_start"] = _opaque_float(shutter.slice_s[0] - start)
            self.motion["slice_len"] = _opaque_float(shutter.slice_s[1])
            self.motion["slice_weight"] = _opaque_float(shutter.slice_s[1] / shutter.exposure_s)

    def _pose_at(self, time, position_sample):
        """(world_rot, centre, t, factor): the camera → world pose of each ray, its time (s) and
        a weight factor (a sub-frame slice: 0 outside the ray's line window, else slice/exposure)."""
        m = self.motion
        if m is None:
            return self.world_rot, self.centre, time, 1.0
        direction = m["direction"]
        if self.readout is not None:
            line = self._readout_line(position_sample, direction)
        elif direction in ("top_to_bottom", "bottom_to_top"):
            line = dr.floor(position_sample.y * self.height)
            line = line if direction == "top_to_bottom" else (self.height - 1) - line
        else:
            line = dr.floor(position_sample.x * self.width)
            line = line if direction == "left_to_right" else (self.width - 1) - line
        factor = 1.0
        if "slice_start" in m:
            line_open = m["open_rel"] + line * m["delay"]
            t_rel = m["slice_start"] + time * m["slice_len"]
            inside = (t_rel >= line_open) & (t_rel < line_open + m["exposure"])
            factor = dr.select(inside, m["slice_weight"], 0.0)
        else:
            t_rel = m["open_rel"] + line * m["delay"] + time * m["exposure"]  # s after the window's start
        f = dr.clip(t_rel * m["scale"], 0.0, POSE_TABLE - 1.0)
        i = mi.UInt32(dr.minimum(dr.floor(f), POSE_TABLE - 2.0))
        a = f - mi.Float(i)
        q0 = [dr.gather(mi.Float, m["q"], i * 4 + k) for k in range(4)]
        q1 = [dr.gather(mi.Float, m["q"], (i + 1) * 4 + k) for k in range(4)]
        c0 = [dr.gather(mi.Float, m["c"], i * 3 + k) for k in range(3)]
        c1 = [dr.gather(mi.Float, m["c"], (i + 1) * 3 + k) for k in range(3)]
        # normalised lerp of neighbouring table poses: they are ω·Δt apart (Δt = window/1023), where
        # it differs from slerp by ~(ω·Δt)³/12 rad, far below float32 (and float32's acos of two
        # such quaternions is 0 anyway)
        w, x, y, z = [p + a * (q - p) for p, q in zip(q0, q1, strict=True)]
        inv = dr.rsqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w * inv, x * inv, y * inv, z * inv
        rot = mi.Matrix3f(
            1 - 2 * (y * y + z * z),
            2 * (x * y - z * w),
            2 * (x * z + y * w),
            2 * (x * y + z * w),
            1 - 2 * (x * x + z * z),
            2 * (y * z - x * w),
            2 * (x * z - y * w),
            2 * (y * z + x * w),
            1 - 2 * (x * x + y * y),
        )
        centre = mi.Point3f(*[p + a * (q - p) for p, q in zip(c0, c1, strict=True)])
        return rot, centre, m["t0"] + t_rel, factor

    def set_camera(self, camera) -> None:
        """Configure everything from a :class:`lenssim.camera.Camera`."""
        if (camera.width, camera.height) != (self.width, self.height):
            raise ValueError("camera resolution differs from the film's")
        self.model_code = _MODEL_CODES[camera.model]
        if camera.is_equirectangular:  # no K: its window instead
            self.set_sphere_window(*camera.sphere_window)
        else:
            self.set_intrinsics(camera.K, camera.affine_scale if camera.is_affine else None)
        self.set_pose(camera.rotation, camera.translation)
        self.blades = int(camera.aperture_blades or 0) if camera.model == "thinlens" else 0
        self.lens_radius = _opaque_float(camera.lens_radius_m)
        self.focus_distance = _opaque_float(camera.focus_distance_m or 1.0)
        self.aperture_rotation = _opaque_float(camera.aperture_rotation_rad)
        self.set_pinhole(camera)
        self.set_lens_system(camera)
        self.set_motion(camera)

    def set_pinhole(self, camera) -> None:
        """A finite pinhole's opening (``camera.pinhole_diameter_m`` > 0 on the pinhole model),
        or the ideal pinhole (None: the code path of an ideal pinhole, bit for bit)."""
        d = float(camera.pinhole_diameter_m)
        if camera.model != "pinhole" or d <= 0.0:
            self.pinhole = None
            return
        self.pinhole = (_opaque_float(0.5 * d), _opaque_float(1.0 / camera.sensor_distance_m))

    def _pinhole_ray(self, x, y, z, aperture_sample):
        """(origin, direction) of a finite pinhole's ray for the chief-ray direction (x, y, z)
        (camera frame): from a uniform point a of the opening towards the scene, direction
        ∝ (x + z·a_x/z', y + z·a_y/z', z), i.e. (x_n + a_x/z', y_n + a_y/z', 1) for z > 0."""
        radius, inv_z = self.pinhole
        a = mi.warp.square_to_uniform_disk_concentric(aperture_sample) * radius
        k = z * inv_z
        return mi.Point3f(a.x, a.y, 0.0), dr.normalize(mi.Vector3f(x + k * a.x, y + k * a.y, z))

    # -- ray generation (traced) ---------------------------------------------------------
    def _aperture_point(self, sample):
        """A point of the aperture (camera frame, metres, z = 0) from a uniform [0,1)² sample."""
        if self.blades >= 3:
            n = self.blades
            scaled = sample.x * n
            index = dr.floor(scaled)
            u_rest = scaled - index
            bary = mi.warp.square_to_uniform_triangle(mi.Point2f(u_rest, sample.y))
            a0 = self.aperture_rotation + index * (2.0 * math.pi / n)
            a1 = a0 + 2.0 * math.pi / n
            v0 = mi.Point2f(dr.cos(a0), dr.sin(a0))
            v1 = mi.Point2f(dr.cos(a1), dr.sin(a1))
            # barycentric (b0, b1) over (v0, v1) with the centre as third vertex
            p = v0 * bary.x + v1 * bary.y
        else:
            p = mi.warp.square_to_uniform_disk_concentric(sample)
        return p * self.lens_radius

    def _camera_ray(self, position_sample, aperture_sample):
        """(origin, direction, weight) in the OpenCV camera frame for one film sample."""
        if self.model_code == 4:  # equirectangular: the sample's longitude and latitude
            lon = self.lon_lo + position_sample.x * self.lon_span
            lat = self.lat_hi - position_sample.y * self.lat_span
            sin_lon, cos_lon = dr.sincos(lon)
            sin_lat, cos_lat = dr.sincos(lat)
            return mi.Point3f(0.0, 0.0, 0.0), mi.Vector3f(cos_lat * sin_lon, -sin_lat, cos_lat * cos_lon), 1.0
        u = position_sample.x * self.width - 0.5
        v = position_sample.y * self.height - 0.5
        weight = 1.0
        if self.lens_rays is not None and self.model_code != 2:
            lr = self.lens_rays
            x, y, z, valid = warp.source_rays_valid_dr(u, v, lr["K"], lr["size"], lr["lens"], lr["channel"], lr["xp"])
            weight = vignetting_factor(
                x, y, z, u, v, lr["K"], lr["size"], lr["lens"], lr["xp"], lr["aperture_radius"], lr["object_distance"]
            )
            if valid is not True:  # a pixel outside a wide model's image circle has no ray: black
                weight = dr.select(valid, weight, 0.0)
                x, y, z = dr.select(valid, x, 0.0), dr.select(valid, y, 0.0), dr.select(valid, z, 1.0)
            if isinstance(z, float):
                z = mi.Float(z)
            if self.model_code == 0:  # a pinhole takes the ray as it is (fisheye: up to 180° and beyond)
                if self.pinhole is not None:
                    return (*self._pinhole_ray(x, y, z, aperture_sample), weight)
                if lr["lens"].distortion.is_wide:  # the wide models' unprojection gives unit rays already
                    return mi.Point3f(0.0, 0.0, 0.0), mi.Vector3f(x, y, z), weight
                return mi.Point3f(0.0, 0.0, 0.0), dr.normalize(mi.Vector3f(x, y, z)), weight
            x, y = x / z, y / z
        else:
            y = (v - self.cy) * self.inv_fy
            x = (u - self.cx - self.skew * y) * self.inv_fx
        if self.model_code == 2:
            return mi.Point3f(x, y, 0.0), mi.Vector3f(0.0, 0.0, 1.0), weight
        if self.model_code == 1:
            focus = mi.Point3f(x * self.focus_distance, y * self.focus_distance, self.focus_distance)
            lens = self._aperture_point(aperture_sample)
            origin = mi.Point3f(lens.x, lens.y, 0.0)
            if self.stop is not None:
                radius2, distance = self.stop
                t = distance / focus.z
                px = origin.x + (focus.x - origin.x) * t
                py = origin.y + (focus.y - origin.y) * t
                weight = weight * dr.select(px * px + py * py <= radius2, 1.0, 0.0)
            return origin, dr.normalize(focus - origin), weight
        if self.model_code == 0 and self.pinhole is not None:
            return (*self._pinhole_ray(x, y, 1.0, aperture_sample), weight)
        return mi.Point3f(0.0, 0.0, 0.0), dr.normalize(mi.Vector3f(x, y, 1.0)), weight

    def _lens_system_sample(self, time, wavelength_sample, position_sample, aperture_sample, active):
        """A ray traced through the real lens (camera model "lens")."""
        ls = self.lens_system
        wavelengths, spectral_weight, hero = [], mi.Spectrum(1.0), None
        if mi.is_spectral:
            wavelengths, spectral_weight = self.sample_wavelengths(
                dr.zeros(mi.SurfaceInteraction3f), wavelength_sample, active
            )
            hero = wavelengths[0]
        mode = self.lens_mode
        if mode == "rgb" and self.lens_all_channels:  # one scene ray weighted for all three channels
            origin_cam, dir_cam, channel_weights = ls.ray_all_channels(position_sample, aperture_sample)
            factor = channel_weights[0] + channel_weights[1] + channel_weights[2]
        else:
            origin_cam, dir_cam, factor, channel = ls.ray(position_sample, aperture_sample, mode, hero)
        world_rot, centre, time, slice_factor = self._pose_at(time, position_sample)
        factor = factor * slice_factor
        origin = world_rot @ mi.Vector3f(*origin_cam) + centre
        direction = world_rot @ mi.Vector3f(*dir_cam)
        if mode == "rgb" and self.lens_all_channels:
            weight = mi.Spectrum(*[w * slice_factor for w in channel_weights])
        elif mode == "rgb":  # the hero channel alone, weight 3 (lens_all_channels off: a benchmark's reference)
            three = factor * 3.0
            weight = mi.Spectrum(
                dr.select(channel == 0, three, 0.0),
                dr.select(channel == 1, three, 0.0),
                dr.select(channel == 2, three, 0.0),
            )
        elif mode == "spectral":
            # the hero wavelength carries the sample; Mitsuba's film averages its wavelengths
            n = dr.size_v(mi.Spectrum)
            weight = spectral_weight * mi.Spectrum(*([factor * n] + [0.0] * (n - 1)))
        else:
            weight = mi.Spectrum(factor)
        ray = mi.Ray3f(mi.Point3f(origin), direction, time, wavelengths)
        # a blocked ray (weight 0) ends at its origin: the scene is not traversed for it
        ray.maxt = dr.select(factor > 0.0, ray.maxt, 0.0)
        return ray, weight

    def sample_ray(self, time, wavelength_sample, position_sample, aperture_sample, active=True):
        if self.lens_system is not None:
            return self._lens_system_sample(time, wavelength_sample, position_sample, aperture_sample, active)
        origin_cam, dir_cam, factor = self._camera_ray(position_sample, aperture_sample)
        world_rot, centre, time, slice_factor = self._pose_at(time, position_sample)
        if not isinstance(slice_factor, float):
            factor = factor * slice_factor
        origin = world_rot @ mi.Vector3f(origin_cam) + centre
        direction = world_rot @ dir_cam
        if mi.is_spectral:
            # the Endpoint's own sampling: it follows the film's sensor response (specfilm's
            # channels) when there is one, else the RGB-response distribution
            wavelengths, weight = self.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), wavelength_sample, active)
        else:
            wavelengths, weight = [], mi.Spectrum(1.0)
        if not isinstance(factor, float) or factor != 1.0:
            weight = weight * mi.Float(factor)
        ray = mi.Ray3f(mi.Point3f(origin), direction, time, wavelengths)
        if not isinstance(slice_factor, float):  # a ray outside its line's window ends at its origin
            ray.maxt = dr.select(slice_factor > 0.0, ray.maxt, 0.0)
        if self.lens_rays is not None and self.lens_rays["lens"].distortion.is_wide:
            # a pixel outside the image circle (weight 0) traces nothing
            ray.maxt = dr.select(factor > 0.0, ray.maxt, 0.0)
        return ray, weight

    def sample_ray_differential(self, time, sample1, sample2, sample3, active=True):
        """:meth:`sample_ray` as a differential ray (Mitsuba's argument names: its AD integrators pass
        them by keyword; sample1 the wavelength's, sample2 the film position's, sample3 the aperture's)."""
        ray, weight = self.sample_ray(time, sample1, sample2, sample3, active)
        return mi.RayDifferential3f(ray), weight

    def bbox(self):
        return mi.ScalarBoundingBox3f()

    def to_string(self):
        return f"LenssimSensor[{self.width}x{self.height}, model={self.model_code}]"


_CLASSES: dict = {}


def sensor_class():
    """The sensor class for the active Mitsuba variant (created once per variant)."""
    variant = mi.variant()
    cls = _CLASSES.get(variant)
    if cls is None:
        methods = {
            k: v
            for k, v in vars(_LenssimSensorMethods).items()
            if not k.startswith("__") or k in ("__init__", "__doc__")
        }
        methods["_mitsuba_base"] = mi.Sensor
        cls = type("LenssimSensor", (mi.Sensor,), methods)
        _CLASSES[variant] = cls
    return cls


def register() -> None:
    """Register the plugin for the active variant (idempotent per variant; re-registering
    after a variant switch points the plugin name at that variant's class)."""
    cls = sensor_class()
    mi.register_sensor(PLUGIN_NAME, lambda props: cls(props))


def is_moving(camera) -> bool:
    """Whether ``camera`` needs per-ray time: a shutter, and a trajectory that moves or a
    sub-frame slice (moving objects under a rolling shutter)."""
    shutter = camera.shutter
    if shutter is None:
        return False
    return (camera.motion is not None and not camera.motion.is_static) or shutter.slice_s is not None


def make_sensor(camera, film: dict, sampler: dict):
    """Instantiate and configure the sensor for ``camera`` (a moving camera's takes Mitsuba's
    time sample: shutter_open 0, shutter_close 1, mapped to seconds by set_motion)."""
    register()
    props: dict[str, Any] = {"type": PLUGIN_NAME, "film": film, "sampler": sampler}
    if is_moving(camera):
        props.update(shutter_open=0.0, shutter_close=1.0)
    sensor = mi.load_dict(props)
    sensor.set_camera(camera)
    return sensor
