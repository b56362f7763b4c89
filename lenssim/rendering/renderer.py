"""The engine state of a validated scene: one loaded Mitsuba scene, many renders.

:class:`Renderer` loads the Mitsuba scene once and keeps one sensor per film size, so
rendering the same scene with a moved camera (or new intrinsics, aperture, focus) only
updates kernel inputs: no reload, no recompilation. It renders radiance
(:meth:`Renderer.render_radiance`); frames (the lens and sensor stages, the truth) are the
pipeline's: ``lenssim.render(scene, renderer=r)`` (:func:`lenssim.frame.pipeline.render`), which
imports this module and is never imported by it.

Samples: ``render.spp`` samples per pixel with the ``stratified`` sampler and a ``box``
reconstruction filter (physical pixel integration, uncorrelated pixel noise; DESIGN.md).
When W·H·spp would exceed the 2³²-lane limit of one kernel launch, the samples are split
into seeded passes (pass i uses seed ``seed + i·2³⁰ mod 2³¹``) and averaged.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from lenssim.base.errors import ConfigError
from lenssim.base.memory import check_fits
from lenssim.camera.equirectangular import rays_from_pixels
from lenssim.motion import objects as moving_objects
from lenssim.rendering import engine, scene_values
from lenssim.rendering.run_info import RunInfo
from lenssim.rendering.samplers import resolve as resolve_sampler
from lenssim.rendering.samplers import sampler_dict, samples_taken
from lenssim.sensor.qe import specfilm_responses

MAX_LANES_PER_PASS = 2**31


def check_memory(width: int, height: int, channels: int, source: str = "<scene>") -> None:
    """Refuse a frame whose film buffers would not fit in the memory available.

    Estimate: film accumulation (C + 2 floats per pixel: channels, alpha, weight), the
    developed image and its numpy copy, ~4 float32 copies of (C + 2) per pixel in all.
    Samples do not add memory (one kernel runs them all; DESIGN.md).
    """
    check_fits(
        width * height * (channels + 2) * 4 * 4,
        source,
        "camera.resolution",
        f"the film of {width}×{height} px",
        "a smaller camera.resolution",
    )


#: Rays per block of :meth:`Renderer.chief_ray_planes` (≈ 0.1 GB of float64 temporaries per block).
DEPTH_BLOCK_RAYS = 1 << 20

#: A frame whose radiance image holds at least this many bytes (64 MiB: about 5.6 MP RGB float32)
#: gives Dr.Jit's cached device memory back once the image is on the host (see
#: :func:`release_device_memory`).
RELEASE_CACHE_BYTES = 64 * 2**20


#: K's entries fx, s, cx, fy, cy as (row, column).
_K_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2))


def _line_pose(mi, line, R_lines, C_lines) -> tuple[Any, Any]:
    """(camera → world rotation ``mi.Matrix3f64``, centre ``mi.Point3d``) of each lane's readout
    ``line`` (``mi.UInt32``), gathered from the per-line R world → camera (L, 3, 3) and centres (L, 3)."""
    import drjit as dr

    R = np.asarray(R_lines, np.float64)
    C = np.asarray(C_lines, np.float64)
    rows = [[dr.gather(mi.Float64, mi.Float64(R[:, j, i]), line) for j in range(3)] for i in range(3)]
    centre = mi.Point3d(*(dr.gather(mi.Float64, mi.Float64(C[:, k]), line) for k in range(3)))
    return mi.Matrix3f64(rows), centre


@dataclasses.dataclass(frozen=True)
class MovingParts:
    """A scene split for tracing rays at their own times (:meth:`Renderer.moving_parts`): the
    moving objects translate (``velocity_m_s``), so a ray at time t meets an object of velocity v
    where the ray shifted by −v·(t − ``time_s``) meets it placed at ``time_s``, at the same
    distance along the ray (a translation keeps directions and lengths).

    ``static``: a Mitsuba scene of every shape but the moving objects' (the base XML's included),
    one shape per object (``optimize=False``: the ids survive); ``movers``: ((velocity (3,)
    float64 m/s, a Mitsuba scene of the objects moving with it, placed where they are at
    ``time_s``), …), one per distinct velocity; ``time_s``: s, on the scene's time axis."""

    time_s: float
    static: Any
    movers: tuple

    def scenes(self) -> list:
        """The static part's Mitsuba scene, then each moving group's."""
        return [self.static, *(scene for _, scene in self.movers)]


def release_device_memory(image_bytes: int) -> None:
    """Return Dr.Jit's cache of freed device buffers (the render's film and kernel temporaries)
    to the system after a large frame (``image_bytes`` ≥ :data:`RELEASE_CACHE_BYTES`).

    Dr.Jit keeps freed buffers for reuse; after a 4096×3072 render they are ~0.15 GB that the
    host-side steps (sensor, sRGB preview, PNG, EXR) would otherwise allocate again on top: the
    peak RSS of ``lenssim render`` at that size fell from 1.13× to 0.98× a bare Mitsuba render
    with an EXR write (``benchmarks/bench_memory.py``). Smaller frames keep the cache: there the next
    frame's re-allocation (page faults) would cost more than the memory is worth.
    """
    if image_bytes >= RELEASE_CACHE_BYTES:
        import drjit as dr

        dr.flush_malloc_cache()


_ROUNDING_SAID: set = set()


def warn_if_rounded(source: str, kind: str, spp: int) -> None:
    """One lenssim warning (once per process, kind and count) when the scene's sampler takes more
    samples than asked (:func:`lenssim.rendering.samplers.samples_taken`); Mitsuba's own line about it only
    reaches lenssim's log (:mod:`lenssim.rendering.engine_log`)."""
    import logging

    taken = samples_taken(kind, spp)
    if taken != spp and (kind, spp) not in _ROUNDING_SAID:
        _ROUNDING_SAID.add((kind, spp))
        logging.getLogger("lenssim").warning(
            f"{source}: render.sampler: {kind!r} takes {taken} samples per rendered pixel for the {spp} asked "
            f"(the truth records both: render.spp, render.samples_per_pixel_taken)"
        )


def film_dict(width: int, height: int, responses=None) -> dict:
    """The film: ``hdrfilm`` (RGB radiance), or ``specfilm`` with one channel per spectral
    ``responses`` entry ((wavelengths nm, values) pairs), e.g. a sensor's QE·T_k·λ/(hc)."""
    if responses:
        film = {
            "type": "specfilm",
            "width": int(width),
            "height": int(height),
            "rfilter": {"type": "box"},
            "component_format": "float32",
        }
        for i, (wl, values) in enumerate(responses):
            film[f"ch{i}"] = {
                "type": "irregular",
                "wavelengths": ",".join(f"{w:.6f}" for w in wl),
                "values": ",".join(f"{v:.9e}" for v in values),
            }
        return film
    return {
        "type": "hdrfilm",
        "width": int(width),
        "height": int(height),
        "rfilter": {"type": "box"},
        "pixel_format": "rgb",
        "component_format": "float32",
        "sample_border": False,
    }


def sensor_responses(scene):
    """specfilm responses for a spectral render with a [sensor]: per sensor colour QE·T_k·λ/(hc)
    (electrons per joule), so each channel is the detected-photon radiance (lenssim.sensor.qe)."""
    if not (scene.render.spectral and scene.sensor is not None):
        return None

    return specfilm_responses(scene.sensor.qe, list(scene.sensor.filters))


def spp_passes(width: int, height: int, spp: int) -> list[int]:
    """Split ``spp`` so that each pass launches at most :data:`MAX_LANES_PER_PASS` lanes."""
    per_pass = max(1, MAX_LANES_PER_PASS // max(1, width * height))
    out = []
    left = spp
    while left > 0:
        n = min(per_pass, left)
        out.append(n)
        left -= n
    return out


class Renderer:
    """A loaded scene ready to render many frames.

    Args:
        scene: a validated :class:`lenssim.scene.loader.Scene`.
        variant: Mitsuba variant or "auto" (default: the scene's ``render.variant``).
    """

    def __init__(self, scene, variant: str | None = None):
        self.scene = scene
        requested = variant or scene.render.variant
        try:
            self.variant = engine.set_variant(requested, spectral=scene.render.spectral)
        except engine.EngineError as exc:
            raise ConfigError(scene.source, "render.variant", str(exc)) from None
        import mitsuba as mi

        from lenssim.rendering import (
            mitsuba_scene,
        )  # not at the top: it imports mitsuba (import lenssim stays free of it)

        self._mi = mi
        t0 = time.perf_counter()
        self.mi_scene = mitsuba_scene.load_scene(scene)
        self.integrator = mi.load_dict(mitsuba_scene.integrator_dict(scene.render))
        self.load_time_s = time.perf_counter() - t0
        self._geometry_key = self.geometry_key(scene)
        self._shown = scene  # the scene whose object and light values mi_scene holds now
        self._unmerged: tuple | None = None  # (scene, its Mitsuba scene without merged meshes): _id_scene
        self._static_part: tuple | None = None  # (what it depends on, its Mitsuba scene): moving_parts
        self._sensors: dict = {}
        self.frames_rendered = 0
        self.loads = 1  # scene loads: 1, plus one per update that could not be made in place

    @staticmethod
    def geometry_key(scene) -> str:
        """What the loaded Mitsuba scene depends on: the structure of its objects and lights
        (:func:`lenssim.rendering.scene_values.structure`: positions, colours, light strengths left out),
        the base XML, integrator and variant.

        Two scenes with the same key render with one :class:`Renderer`: the camera, spp, seed,
        lens and sensor passes, and the updatable object and light values may all differ.
        """
        import json

        r = scene.render
        return json.dumps(
            {
                **scene_values.structure(scene),
                "base": str(scene.base),
                "integrator": r.integrator,
                "max_depth": r.max_depth,
                "variant": r.variant,
                "spectral": r.spectral,
                "sampler": r.sampler,
            },
            sort_keys=True,
            default=str,
        )

    def accepts(self, scene) -> bool:
        """True when ``scene`` can be rendered by this Renderer without reloading."""
        return self.geometry_key(scene) == self._geometry_key

    def reload(self, scene) -> None:
        """Load ``scene``'s Mitsuba scene in place of the current one (a sub-frame of moving
        objects: their placement is not updatable in place, see :mod:`lenssim.rendering.scene_values`);
        the compiled kernels stay."""
        from lenssim.rendering import (
            mitsuba_scene,
        )  # not at the top: it imports mitsuba (import lenssim stays free of it)

        self.mi_scene = mitsuba_scene.load_scene(scene)
        self._shown = scene
        self.loads += 1

    def use(self, scene) -> None:
        """Give the loaded Mitsuba scene ``scene``'s object and light values (``accepts(scene)``
        must hold): set in place (:func:`lenssim.rendering.scene_values.update`), or, where Mitsuba does
        not expose one, by loading the scene again (counted in :attr:`loads`)."""
        if scene is self._shown or (scene.objects == self._shown.objects and scene.lights == self._shown.lights):
            self._shown = scene
            return
        from lenssim.rendering import (
            mitsuba_scene,
            scene_values,
        )  # not at the top: it imports mitsuba (import lenssim stays free of it)

        if not scene_values.update(self.mi_scene, self._shown, scene):
            self.mi_scene = mitsuba_scene.load_scene(scene)
            self.loads += 1
        self._shown = scene

    def _sensor(self, camera, spp: int, scene, rgb_film: bool = False):
        """The ray-generating sensor for ``camera`` (cached per size, sampler, film and motion); its
        film the scene's (a spectral sensor's ``specfilm``), or with ``rgb_film`` an ``hdrfilm``
        (Mitsuba's specfilm takes no AOV channels: the filtered planes' render)."""
        from lenssim.rendering import raygen  # not at the top: it imports drjit (import lenssim stays free of it)

        warn_if_rounded(scene.source, resolve_sampler(scene.render.sampler, spp), spp)
        responses = None if rgb_film else sensor_responses(scene)
        resp_key = None if responses is None else hash(tuple(float(v) for _, vals in responses for v in vals[::7]))
        key = (
            camera.width,
            camera.height,
            resolve_sampler(scene.render.sampler, spp),
            resp_key,
            raygen.is_moving(camera),
        )
        sensor = self._sensors.get(key)
        if sensor is None:
            check_memory(camera.width, camera.height, 3 if responses is None else len(responses), scene.source)
            sensor = raygen.make_sensor(
                camera, film_dict(camera.width, camera.height, responses), sampler_dict(scene.render.sampler, spp)
            )
            self._sensors[key] = sensor
        else:
            sensor.set_camera(camera)
        return sensor

    def render_radiance(
        self,
        camera,
        spp: int,
        seed: int,
        lens_rays=None,
        device: bool = False,
        stop=None,
        scene=None,
        readout=None,
        integrator=None,
    ):
        """The radiance image for ``camera``: (H, W, C) float32 numpy array.

        Ideal (no lens effects) unless ``lens_rays = (lens, channel)`` asks for the ray-space
        lens mode (see :meth:`LenssimSensor.set_lens_rays`). ``device=True`` returns the Dr.Jit
        tensor instead (no copy to the host; for passes that run on the device next).
        ``stop = (radius_m, distance_m)``: a mechanical stop clipping the thin lens's rays.
        ``scene``: whose sampler and spectral responses to use (default: the Renderer's; any
        scene it :meth:`accepts`). ``readout``: the output camera whose rows a rolling shutter
        reads, when ``camera`` is the warp's ideal one (:class:`lenssim.base.stage.RenderRequest`).
        ``integrator``: another Mitsuba integrator than the scene's (the filtered planes':
        :mod:`lenssim.rendering.planes_integrator`); its image then holds that integrator's channels.
        """
        import drjit as dr

        mi = self._mi
        sensor = self._sensor(camera, spp, scene if scene is not None else self.scene, rgb_film=integrator is not None)
        if lens_rays is None:
            sensor.set_lens_rays(None)
        else:
            sensor.set_lens_rays(*lens_rays[:2], camera, size=lens_rays[2] if len(lens_rays) > 2 else None)
        sensor.set_stop(*(stop or (None, None)))
        sensor.set_readout(readout, camera)
        passes = spp_passes(camera.width, camera.height, spp)
        acc = None
        taken = 0
        for i, n in enumerate(passes):
            pass_seed = (seed + i * 2**30) % 2**31
            img = mi.render(
                self.mi_scene, sensor=sensor, integrator=integrator or self.integrator, spp=int(n), seed=int(pass_seed)
            )
            taken += int(sensor.sampler().sample_count())
            if len(passes) == 1:
                acc = img
            else:  # weighted mean of the passes, accumulated on the device
                acc = img * (n / spp) if acc is None else acc + img * (n / spp)
                dr.eval(acc)
        self.last_sample_count = taken
        if device:
            dr.eval(acc)
            dr.sync_thread()  # LLVM kernels run asynchronously: the render's time stays the render's
            return acc
        host = np.array(acc, dtype=np.float32)
        del acc, img
        release_device_memory(host.nbytes)
        return host

    def shape_keys(self) -> list[str]:
        """The keys of the loaded Mitsuba scene's shapes (``object_<i>``, ``base_shape_<i>``:
        :func:`lenssim.rendering.mitsuba_scene.scene_dict`), in Mitsuba's order."""
        return [shape.id() for shape in self.mi_scene.shapes()]

    def depth_map(self, camera, rays_camera=None) -> np.ndarray:
        """Camera-space z (metres) of the first surface along each pixel centre's chief ray; for
        the equirectangular camera (``camera.depth_along_ray``) the distance along the ray instead
        (z means nothing over a sphere: it is negative behind the camera and 0 at its sides).

        ``rays_camera`` (H·W, 3): the chief-ray directions in the camera frame (e.g. through a
        lens distortion); default: the ideal ones, K⁻¹·(u, v, 1). The ``depth`` plane of
        :meth:`chief_ray_planes`.
        """
        return self.chief_ray_planes(camera, rays_camera, ("depth",))["depth"]

    def chief_ray_planes(
        self,
        camera,
        rays_camera=None,
        planes=("depth",),
        shape_ids=None,
        pixel_poses=None,
        origins_camera=None,
        motion=None,
    ) -> dict[str, np.ndarray]:
        """Per-pixel planes of the surface each pixel centre's chief ray hits first: one
        ``ray_intersect`` per block of :data:`DEPTH_BLOCK_RAYS` rays gives every plane asked
        (each ray's arithmetic is its own: the same values as one whole-frame pass, without its
        ~10 float64 copies of the frame's rays, 3 GB at 4096×3072).

        ``rays_camera``: as :meth:`depth_map`; ``origins_camera`` (H·W, 3), metres, camera frame: where
        each of those rays starts (a lens system's chief rays leave the front of the lens, not the
        camera centre); default: the centre. ``planes``, any of (name: shape, dtype):

        - ``depth``: (H, W) float32, as :meth:`depth_map` (``inf``: no surface);
        - ``position``: (H, W, 3) float32, the hit point, world frame, metres;
        - ``normal`` / ``normal_camera``: (H, W, 3) float32, the unit shading normal
          (Mitsuba's, facing the side its shape calls outside), world / camera frame (R·n);
        - ``albedo``: (H, W, 3) float32, the BSDF's diffuse reflectance at the hit
          (``eval_diffuse_reflectance``; linear RGB; a spectral variant's as linear sRGB under
          D65, normalised so that a unit reflectance is (1, 1, 1): 64 wavelengths, stratified);
        - ``uv``: (H, W, 2) float32, the surface's texture coordinates;
        - ``ray_point``: (H, W, 3) float64, the hit as origin + t·direction of the float64 ray
          (exactly on the pixel's chief ray: it projects back to the pixel centre to ~1e-12 px,
          where Mitsuba's float32 ``position`` is good to ~1e-7 of the shape's size);
        - ``instance`` / ``class``: (H, W) uint32, the hit shape's ids from ``shape_ids``
          ({shape key in the loaded scene (``object_<i>``): (instance id, class id)}), 0 for
          no surface or a shape it does not list.

        Float planes are NaN where no surface is hit (and where the ray is NaN: no ray).

        ``pixel_poses`` (a rolling shutter's moving camera): ``pixel_poses(u, v)`` → (each pixel's
        readout line (n,) int, R world → camera (L, 3, 3) and centre (L, 3) m of each line), so
        that each chief ray leaves the camera where it was when its line was exposed; None:
        ``camera``'s pose for every ray (a global shutter passes the camera at its reference time).

        ``motion`` (a rolling shutter's moving objects): (``parts``, ``times(u, v)`` → each pixel's
        time (n,) s), ``parts`` a :class:`MovingParts` of the scene: each ray meets the moving
        objects where they are at its pixel's time (:meth:`_intersect_moving`), in place of the
        loaded scene; ``position`` is then the hit where the object is at that time. None: the
        loaded scene as it stands.
        """
        w, h = camera.width, camera.height
        n = w * h
        rays = None if rays_camera is None else np.asarray(rays_camera).reshape(-1, 3)
        traced, lut = self.mi_scene, None
        if {"instance", "class"} & set(planes):
            if motion is None:
                traced = self._id_scene(shape_ids or {})
                lut = self._shape_lut(shape_ids or {}, traced)
            else:
                lut = self._parts_lut(shape_ids or {}, motion[0])
        out: dict[str, np.ndarray] = {}
        for start in range(0, n, DEPTH_BLOCK_RAYS):
            stop = min(n, start + DEPTH_BLOCK_RAYS)
            block = self._chief_block(
                camera,
                start,
                stop,
                None if rays is None else rays[start:stop],
                planes,
                lut,
                pixel_poses,
                traced,
                None if origins_camera is None else np.asarray(origins_camera).reshape(-1, 3)[start:stop],
                motion,
            )
            for name, values in block.items():
                if name not in out:
                    out[name] = np.empty((n, *values.shape[1:]), values.dtype)
                out[name][start:stop] = values
        return {name: values.reshape(h, w, *values.shape[1:]) for name, values in out.items()}

    def chief_ray_points(self, camera, line_poses=None) -> tuple[Any, Any]:
        """The ``ray_point`` plane of :meth:`chief_ray_planes` for an ideal camera (perspective, its
        chief rays K⁻¹·(u, v, 1) from its centre), kept on the device: (points, hit), ``points`` a
        float64 ``mi.Point3d`` (world, m) per pixel, row-major, NaN where ``hit`` (``mi.Bool``) is
        False. The same arithmetic as the plane: the ray in float64, traced in float32, the hit
        origin + t·direction in float64; one ``ray_intersect`` for the whole frame, evaluated.

        ``line_poses`` (a rolling shutter's moving camera): (``line_of(u, v)`` → each pixel's
        readout line (Dr.Jit float64 pixel coordinates in, an integer-valued line out), R world →
        camera (L, 3, 3), centre (L, 3) m of each line); None: ``camera``'s pose for every ray.
        Every pose and intrinsic is an opaque kernel input: a new frame compiles nothing."""
        import drjit as dr

        mi = self._mi
        origin, d_w = self._device_chief_rays(camera, line_poses)[2:]
        ray = mi.Ray3f(mi.Point3f(origin), mi.Vector3f(d_w))
        si = self.mi_scene.ray_intersect(ray)
        hit = si.is_valid()
        points = dr.select(hit, origin + mi.Float64(si.t) * d_w, dr.nan)
        dr.eval(points, hit)
        return points, hit

    def chief_ray_points_moving(self, camera, line_poses, parts: MovingParts, times) -> tuple[Any, Any, Any]:
        """:meth:`chief_ray_points` with each ray meeting the moving objects where they are at its
        pixel's time: (points, hit, velocity), ``velocity`` a float64 ``mi.Vector3d`` (m/s) of the
        object each ray hits (0 for a still surface or none). ``parts``: :meth:`moving_parts`;
        ``times(u, v)``: each pixel's time (s, ``mi.Float64``) from Dr.Jit float64 pixel
        coordinates. The static part and each moving group are traced (one ``ray_intersect``
        each, the group's rays shifted by −v·(t − ``parts.time_s``): the arithmetic of
        :meth:`_intersect_moving`) and the nearest hit kept; velocities and ``parts.time_s`` are
        opaque kernel inputs."""
        import drjit as dr

        mi = self._mi
        u, v, origin, d_w = self._device_chief_rays(camera, line_poses)
        dt = times(u, v) - dr.opaque(mi.Float64, float(parts.time_s))
        direction = mi.Vector3f(d_w)
        si = parts.static.ray_intersect(mi.Ray3f(mi.Point3f(origin), direction))
        t, hit = si.t, si.is_valid()
        velocity = mi.Vector3d(0.0)
        for moving_v, mover in parts.movers:
            vel = dr.opaque(mi.Vector3d, np.asarray(moving_v, np.float64).tolist())
            hit_j = mover.ray_intersect(mi.Ray3f(mi.Point3f(origin - dt * vel), direction))
            nearer = hit_j.is_valid() & (hit_j.t < t)
            t = dr.select(nearer, hit_j.t, t)
            hit = hit | nearer
            velocity = dr.select(nearer, vel, velocity)
        points = dr.select(hit, origin + mi.Float64(t) * d_w, dr.nan)
        velocity = dr.select(hit, velocity, 0.0)
        dr.eval(points, hit, velocity)
        return points, hit, velocity

    def _device_chief_rays(self, camera, line_poses) -> tuple[Any, Any, Any, Any]:
        """(u, v ``mi.Float64`` pixel coordinates, origins ``mi.Point3d``, unit directions
        ``mi.Vector3d`` world) of an ideal camera's chief rays on the device (:meth:`chief_ray_points`)."""
        import drjit as dr

        mi = self._mi
        w, n = camera.width, camera.width * camera.height
        index = dr.arange(mi.UInt32, n)
        v = mi.Float64(index // w)
        u = mi.Float64(index - (index // w) * w)
        fx, s, cx, fy, cy = (dr.opaque(mi.Float64, float(camera.K[i, j])) for i, j in _K_ENTRIES)
        y = (v - cy) / fy
        d_cam = mi.Vector3d((u - cx - s * y) / fx, y, 1.0)
        d_cam = d_cam / dr.norm(d_cam)  # as the plane's numpy d / |d| (dr.normalize multiplies by rsqrt)
        if line_poses is None:
            world_from_camera = dr.opaque(mi.Matrix3f64, np.asarray(camera.rotation, np.float64).T.tolist())
            origin = dr.opaque(mi.Point3d, np.asarray(camera.centre, np.float64).tolist())
        else:
            line_of, R_lines, C_lines = line_poses
            world_from_camera, origin = _line_pose(mi, mi.UInt32(line_of(u, v)), R_lines, C_lines)
        d_w = world_from_camera @ d_cam
        return u, v, origin, d_w

    def occluded_points(self, origins, targets, active, rel_eps: float) -> Any:
        """:meth:`occluded` on the device: ``mi.Bool``, a surface of the loaded scene lies between
        each origin (``mi.Point3d``, one for all or one per target, world, m) and its target
        (``mi.Point3d``) closer than (1 − ``rel_eps``)·distance; False where ``active`` is False or
        the segment is NaN or empty. One ``ray_test`` for all, evaluated."""
        import drjit as dr

        blocked = self._segments_blocked(self.mi_scene, origins, targets, active, rel_eps)
        dr.eval(blocked)
        return blocked

    def occluded_points_moving(self, origins, targets, active, parts: MovingParts, dt, rel_eps: float) -> Any:
        """:meth:`occluded_points` against the moving objects where they are at each segment's
        time: the static part of ``parts`` (:meth:`moving_parts`) as it is, each moving group's
        with the segment shifted by −v·``dt`` (``dt``: ``mi.Float64`` s per segment, its time
        minus ``parts.time_s``; velocities opaque). One ``ray_test`` per part, evaluated."""
        import drjit as dr

        mi = self._mi
        blocked = self._segments_blocked(parts.static, origins, targets, active, rel_eps)
        for moving_v, mover in parts.movers:
            by = dt * dr.opaque(mi.Vector3d, np.asarray(moving_v, np.float64).tolist())
            blocked = blocked | self._segments_blocked(mover, origins - by, targets - by, active, rel_eps)
        dr.eval(blocked)
        return blocked

    def _segments_blocked(self, traced, origins, targets, active, rel_eps: float) -> Any:
        """:meth:`occluded_points` in the Mitsuba scene ``traced``, not evaluated."""
        import drjit as dr

        mi = self._mi
        d = targets - origins
        dist = dr.norm(d)
        ok = active & dr.isfinite(dist) & (dist > 0)
        ray = mi.Ray3f(mi.Point3f(origins), mi.Vector3f(d / dist))
        ray.maxt = mi.Float(dr.select(ok, dist * (1.0 - rel_eps), 0.0))
        return traced.ray_test(ray, ok) & ok

    def moving_parts(self, scene, time_s: float) -> MovingParts:
        """``scene`` (one this Renderer :meth:`accepts`) split into its still shapes and its moving
        objects (:func:`lenssim.motion.objects.moving`) placed where they are at ``time_s`` (s),
        grouped by velocity: :class:`MovingParts`, to trace rays at their own times. The still
        part is kept while the still objects and the base stay the same; the moving groups are
        loaded for each call (a few shapes)."""
        mi = self._mi
        from lenssim.rendering import mitsuba_scene  # not at the top: it imports mitsuba

        movers = moving_objects.moving(scene)
        still = [obj for i, obj in enumerate(scene.objects) if i not in movers]
        key = (str(scene.base), still, tuple(movers))
        cached = self._static_part
        if cached is not None and cached[0] == key:
            static = cached[1]
        else:
            entries: dict = {"type": "scene"}
            if scene.base is not None:
                base = mitsuba_scene.base_entries(scene.base, scene.source)
                entries.update({k: shape for k, shape in base.items() if k.startswith("base_shape_")})
            for i, obj in enumerate(scene.objects):
                if i not in movers:
                    entries[f"object_{i}"] = mitsuba_scene.shape_entry(obj, scene.source, i)
            static = mi.load_dict(entries, optimize=False)
            self._static_part = (key, static)
        placed = moving_objects.scene_at(scene, time_s)
        groups: dict[tuple, dict] = {}
        for i in movers:
            velocity = tuple(float(c) for c in placed.objects[i]["velocity_m_s"])
            entry = mitsuba_scene.shape_entry(placed.objects[i], scene.source, i)
            groups.setdefault(velocity, {"type": "scene"})[f"object_{i}"] = entry
        loaded = tuple((np.array(v, np.float64), mi.load_dict(d, optimize=False)) for v, d in groups.items())
        return MovingParts(float(time_s), static, loaded)

    def _parts_lut(self, shape_ids: dict, parts: MovingParts) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_shape_lut` over every Mitsuba scene of ``parts`` (registry ids are global)."""
        tables = [self._shape_lut(shape_ids, traced) for traced in parts.scenes()]
        size = max(len(table[0]) for table in tables)
        instance, klass = np.zeros(size, np.uint32), np.zeros(size, np.uint32)
        for ids, classes in tables:
            instance[: len(ids)] = np.maximum(instance[: len(ids)], ids)
            klass[: len(classes)] = np.maximum(klass[: len(classes)], classes)
        return instance, klass

    def _id_scene(self, shape_ids: dict):
        """The Mitsuba scene to trace for the instance and class planes: the loaded one when it has a
        shape of its own for every key of ``shape_ids``; else the same scene loaded once more without
        Mitsuba's optimisations (``optimize=False``: one shape per object), kept while the loaded
        scene shows the same scene values. Mitsuba's ``load_dict`` merges meshes that share an equal
        material into one shape that keeps no object's key (a cube and a rectangle of one colour
        would both be id 0); the colour image keeps the merged scene, bit for bit."""
        keys = {shape.id() for shape in self.mi_scene.shapes()}
        if set(shape_ids) <= keys:
            return self.mi_scene
        cached = self._unmerged
        shown = self._shown
        if cached is not None and cached[0].objects == shown.objects and cached[0].lights == shown.lights:
            return cached[1]
        from lenssim.rendering import mitsuba_scene  # not at the top: it imports mitsuba

        unmerged = mitsuba_scene.load_scene(self._shown, optimize=False)
        self._unmerged = (self._shown, unmerged)
        return unmerged

    def _shape_lut(self, shape_ids: dict, traced=None) -> tuple[np.ndarray, np.ndarray]:
        """(instance ids, class ids) indexed by the Mitsuba registry id of each shape of the loaded
        scene (what ``dr.reinterpret_array(mi.UInt32, si.shape)`` gives a hit), 0 elsewhere."""
        import drjit as dr

        mi = self._mi
        traced = self.mi_scene if traced is None else traced
        shapes = traced.shapes()
        registry = np.array(dr.reinterpret_array(mi.UInt32, traced.shapes_dr()), dtype=np.int64).ravel()
        size = int(registry.max()) + 1 if len(registry) else 1
        instance, klass = np.zeros(size, np.uint32), np.zeros(size, np.uint32)
        for shape, rid in zip(shapes, registry, strict=True):
            ids = shape_ids.get(shape.id())
            if ids is not None:
                instance[rid], klass[rid] = ids
        return instance, klass

    def _chief_block(
        self,
        camera,
        start,
        stop,
        rays_camera,
        planes=("depth",),
        lut=None,
        pixel_poses=None,
        traced=None,
        origins_camera=None,
        motion=None,
    ) -> dict[str, np.ndarray]:
        """:meth:`chief_ray_planes` for the pixels start … stop − 1 (row-major), traced in ``traced``
        (default: the loaded scene), or with ``motion`` in its parts at each pixel's time."""
        import drjit as dr

        mi = self._mi
        w = camera.width
        idx = np.arange(start, stop)
        v, u = (idx // w).astype(np.float64), (idx % w).astype(np.float64)
        K = camera.K
        if camera.is_equirectangular:
            d_cam = rays_from_pixels(np.stack([u, v], -1), (w, camera.height), *camera.sphere_window)
            o_cam = np.zeros_like(d_cam)
        elif rays_camera is not None:
            d_cam = np.asarray(rays_camera, np.float64).reshape(-1, 3)
            d_cam = d_cam / np.linalg.norm(d_cam, axis=1, keepdims=True)
            o_cam = np.zeros_like(d_cam) if origins_camera is None else np.asarray(origins_camera, np.float64)
        elif camera.is_affine:
            A = camera.affine_matrix
            y = (v - A[1, 3]) / A[1, 1]
            x = (u - A[0, 3] - A[0, 1] * y) / A[0, 0]
            o_cam = np.stack([x, y, np.zeros_like(x)], -1).reshape(-1, 3)
            d_cam = np.broadcast_to([0.0, 0.0, 1.0], o_cam.shape)
        else:
            y = (v - K[1, 2]) / K[1, 1]
            x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
            d_cam = np.stack([x, y, np.ones_like(x)], -1).reshape(-1, 3)
            d_cam = d_cam / np.linalg.norm(d_cam, axis=1, keepdims=True)
            o_cam = np.zeros_like(d_cam)
        rt = camera.rotation.T
        R_px = None  # per line: (the pixels of each line, R world → camera of each)
        if pixel_poses is not None:  # each pixel's ray from the pose of its own readout line
            line, R_lines, C_lines = pixel_poses(u, v)
            order = np.argsort(line, kind="stable")
            groups = np.split(order, np.flatnonzero(np.diff(line[order])) + 1)
            R_px = [(g, R_lines[line[g[0]]]) for g in groups if len(g)]
            d_w, o_w = np.empty_like(d_cam), np.empty_like(d_cam)
            for g, R_l in R_px:  # row vectors: Rᵀ·d is d·R
                d_w[g] = d_cam[g] @ R_l
                o_w[g] = C_lines[line[g[0]]] + (
                    o_cam[g] @ R_l if camera.is_affine or origins_camera is not None else 0.0
                )
        elif camera.is_affine or origins_camera is not None:
            o_w = o_cam @ rt.T + camera.centre
        else:  # every ray leaves the centre: 0·R + C is C, bit for bit, without the product
            o_w = np.broadcast_to(np.asarray(camera.centre, np.float64), d_cam.shape)
        if R_px is None:
            d_w = d_cam @ rt.T
        ray = mi.Ray3f(
            mi.Point3f(*[mi.Float(c.astype(np.float32)) for c in o_w.T]),
            mi.Vector3f(*[mi.Float(c.astype(np.float32)) for c in d_w.T]),
        )
        if motion is None:
            si = (self.mi_scene if traced is None else traced).ray_intersect(ray)
        else:
            si = self._intersect_moving(motion, ray, o_w, u, v)
        hit = si.is_valid()
        kernel: dict = {"t": dr.select(hit, si.t, dr.inf)}
        # every other plane is finished in the same kernel: NaN off the surfaces, the normal's
        # camera frame, the ids looked up by the hit shape's registry id
        nan = dr.nan
        if "position" in planes:
            kernel["position"] = dr.select(hit, si.p, nan)
        if "normal" in planes or ("normal_camera" in planes and R_px is not None):
            kernel["normal"] = dr.select(hit, si.sh_frame.n, nan)
        if "normal_camera" in planes and R_px is None:
            rotation = mi.Matrix3f(camera.rotation.astype(np.float32).tolist())
            kernel["normal_camera"] = dr.select(hit, rotation @ si.sh_frame.n, nan)
        if "uv" in planes:
            kernel["uv"] = dr.select(hit, si.uv, nan)
        if "albedo" in planes:
            kernel["albedo"] = dr.select(hit, self._albedo(si, ray, hit), nan)
        if lut is not None:
            rid: Any = dr.reinterpret_array(mi.UInt32, si.shape)  # the hit shape's registry id (0: none)
            known = hit & (rid < len(lut[0]))
            for name, table in zip(("instance", "class"), lut, strict=True):
                if name in planes:
                    kernel[name] = dr.gather(mi.UInt32, mi.UInt32(table), rid, known)
        dr.eval(*kernel.values())  # one kernel for every plane of the block
        t = np.array(kernel.pop("t"), dtype=np.float64)
        out: dict[str, np.ndarray] = {}
        if "depth" in planes:
            z = t * d_cam[:, 2] if origins_camera is None else o_cam[:, 2] + t * d_cam[:, 2]
            out["depth"] = (t if camera.depth_along_ray else z).astype(np.float32)
        if "ray_point" in planes:
            out["ray_point"] = np.where(np.isfinite(t)[:, None], o_w + t[:, None] * d_w, np.nan)
        for name, value in kernel.items():
            host = np.array(value)  # (C, n) for a vector, (n,) for ids
            out[name] = host.T if host.ndim == 2 else host
        if R_px is not None and "normal_camera" in planes:  # each pixel's own R·n
            n_w = (out["normal"] if "normal" in planes else out.pop("normal")).astype(np.float64)
            n_c = np.empty_like(n_w)
            for g, R_l in R_px:
                n_c[g] = n_w[g] @ R_l.T
            out["normal_camera"] = n_c.astype(np.float32)
        return out

    def _intersect_moving(self, motion, ray, o_w, u, v):
        """The nearest hit of ``ray`` (``mi.Ray3f``, its float64 origins ``o_w`` (n, 3)) among the
        parts of ``motion`` = (:class:`MovingParts`, ``times(u, v)`` s): the static part traced as
        it is; each moving group with the ray's origin shifted by −v·(t − ``time_s``) (float64,
        then float32), so it meets the group where it is at the ray's time t, at the same distance
        along the ray. The interaction's ``p`` is moved back by v·(t − ``time_s``)."""
        import drjit as dr

        mi = self._mi
        parts, times = motion
        dt = np.asarray(times(u, v), np.float64) - parts.time_s
        si = parts.static.ray_intersect(ray)
        shift = mi.Vector3f(0.0)
        for moving_v, mover in parts.movers:
            by = dt[:, None] * np.asarray(moving_v, np.float64)  # (n, 3) m: its move since time_s
            origin = o_w - by
            shifted = mi.Ray3f(mi.Point3f(*[mi.Float(c.astype(np.float32)) for c in origin.T]), ray.d)
            hit_j = mover.ray_intersect(shifted)
            nearer = hit_j.is_valid() & (hit_j.t < si.t)
            si = dr.select(nearer, hit_j, si)
            shift = dr.select(nearer, mi.Vector3f(*[mi.Float(c.astype(np.float32)) for c in by.T]), shift)
        si.p = si.p + shift
        return si

    def occluded_moving(self, origins, targets, parts: MovingParts, times_s, rel_eps: float) -> np.ndarray:
        """:meth:`occluded` against the moving objects where they are at each segment's time
        ``times_s`` (n,) s: the static part of ``parts`` (:meth:`moving_parts`) as it is, each
        moving group's with the segment (origin and target) shifted by −v·(t − ``parts.time_s``)."""
        o = np.asarray(origins, np.float64)
        p = np.asarray(targets, np.float64).reshape(-1, 3)
        blocked = self._occluded_in(parts.static, o, p, rel_eps)
        if not parts.movers:
            return blocked
        o = np.broadcast_to(o, p.shape)
        dt = np.asarray(times_s, np.float64) - parts.time_s
        for moving_v, mover in parts.movers:
            by = dt[:, None] * np.asarray(moving_v, np.float64)
            blocked |= self._occluded_in(mover, o - by, p - by, rel_eps)
        return blocked

    def occluded(self, origins, targets, rel_eps: float) -> np.ndarray:
        """(n,) bool: a surface of the loaded scene lies on the segment from each origin (n, 3), or
        one origin (3,) for all, to its target (n, 3) (world, m) closer than (1 − ``rel_eps``)·distance
        to the origin (one ``ray_test`` per block of :data:`DEPTH_BLOCK_RAYS`); False for rows with
        a NaN."""
        return self._occluded_in(self.mi_scene, origins, targets, rel_eps)

    def _occluded_in(self, traced, origins, targets, rel_eps: float) -> np.ndarray:
        """:meth:`occluded` in the Mitsuba scene ``traced``."""
        import drjit as dr

        mi = self._mi
        o_all = np.asarray(origins, np.float64)
        p_all = np.asarray(targets, np.float64).reshape(-1, 3)
        out = np.zeros(len(p_all), bool)
        for start in range(0, len(p_all), DEPTH_BLOCK_RAYS):
            stop = min(len(p_all), start + DEPTH_BLOCK_RAYS)
            o = o_all if o_all.ndim == 1 else o_all[start:stop]
            d = p_all[start:stop] - o
            dist = np.sqrt(np.einsum("ni,ni->n", d, d))
            ok = np.isfinite(dist) & (dist > 0)
            with np.errstate(all="ignore"):
                d /= dist[:, None]
            if o.ndim == 1:  # one centre for all: opaque, so that the next frame's compiles no kernel
                origin = [dr.opaque(mi.Float, float(c)) for c in o]
            else:
                origin = [mi.Float(c.astype(np.float32)) for c in o.T]
            ray = mi.Ray3f(mi.Point3f(*origin), mi.Vector3f(*[mi.Float(c.astype(np.float32)) for c in d.T]))
            ray.maxt = mi.Float(np.where(ok, dist * (1.0 - rel_eps), 0.0).astype(np.float32))
            blocked = traced.ray_test(ray, mi.Bool(ok))
            dr.eval(blocked)
            out[start:stop] = np.array(blocked, dtype=bool) & ok
        return out

    def _albedo(self, si, ray, active):
        """The BSDF's diffuse reflectance at ``si`` as linear RGB (Color3f); see
        :meth:`chief_ray_planes`."""

        mi = self._mi
        bsdf = si.bsdf(ray)
        if not mi.is_spectral:
            value = bsdf.eval_diffuse_reflectance(si, active)
            if mi.is_monochromatic:  # one channel: grey
                return mi.Color3f(value[0], value[0], value[0])
            return mi.Color3f(value[0], value[1], value[2])
        # spectral: ∫ x̄ρD65 / ∫ x̄D65 per sRGB channel, over 16 strata × 4 wavelengths of
        # Mitsuba's RGB-importance distribution (a reflectance given as RGB comes back to 1e-3)
        d65 = mi.load_dict({"type": "d65"})
        strata = 16
        acc, white = mi.Color3f(0.0), mi.Color3f(0.0)
        for k in range(strata):
            lanes = mi.Spectrum([(k + 0.5 + j * strata) / (4 * strata) for j in range(4)])
            wavelengths, inv_pdf = mi.sample_rgb_spectrum(lanes)
            si.wavelengths = wavelengths
            illuminant = d65.eval(si, active) * inv_pdf
            acc += mi.spectrum_to_srgb(bsdf.eval_diffuse_reflectance(si, active) * illuminant, wavelengths, active)
            white += mi.spectrum_to_srgb(illuminant, wavelengths, active)
        return acc / white

    def run_info(
        self, spp: int, seed: int, sampler: str, samples_taken: int, n_channels: int, wall_time_s: float | None
    ) -> RunInfo:
        """The truth's ``render`` entry for a frame this Renderer made (its variant and the
        Mitsuba and Dr.Jit versions filled in)."""
        import drjit
        import mitsuba as mi

        return RunInfo(
            variant=self.variant,
            spp=int(spp),
            seed=int(seed),
            sampler=sampler,
            samples_per_pixel_taken=int(samples_taken),
            n_channels=int(n_channels),
            mitsuba_version=mi.MI_VERSION,  # type: ignore[arg-type]  # mitsuba's stub: variant names typed object
            drjit_version=drjit.__version__,  # type: ignore[attr-defined]  # drjit's stub leaves out __version__
            wall_time_s=wall_time_s,
        )
