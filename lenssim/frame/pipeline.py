"""From a scene to its output files: stages → render → image steps → truth → EXR/PNG/JSON.

:func:`render_frame` makes a :class:`~lenssim.frame.result.FrameResult` through the scene's frame
stages (:mod:`lenssim.base.stage`: the lens's, then the sensor); :func:`write_outputs` writes one
with the scene's render settings. It is the one frame path: ``lenssim render`` (through
:func:`render_to_files`), the Python API (:func:`render`, which ``lenssim.render`` calls),
batch, calib, dof, dolly and sequence all make their frames with it, so
a frame is the same whichever door it came through (``tests/core/test_one_frame_path.py``). One
:class:`~lenssim.rendering.renderer.Renderer` can be passed in so many frames reuse one loaded scene.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lenssim.base.atomic import file_set, write_bytes
from lenssim.base.errors import ConfigError
from lenssim.base.exr import DEFAULT_ZIP_LEVEL, electrons_channels, exr_attributes, write_exr
from lenssim.base.jsonfile import write_json
from lenssim.base.names import check_file_stem
from lenssim.base.png import encode as png_encode
from lenssim.base.raw import check_dn, write_raw_tiff
from lenssim.base.schema import check_value
from lenssim.base.srgb import preview_8bit
from lenssim.base.stage import FrameContext, RenderRequest
from lenssim.base.timings import FrameClock
from lenssim.frame import aovs as aov_planes
from lenssim.frame import flow as flow_planes
from lenssim.frame.dng_output import dng_spec
from lenssim.frame.filtered import FILTERED, filtered_planes
from lenssim.frame.result import FrameResult
from lenssim.frame.stage_registry import stages_for
from lenssim.frame.truth import build_truth, depth_entry, merged
from lenssim.lenssystem.pixel_chief import THROUGH_LENS_SYSTEM, camera_chief_rays
from lenssim.motion import objects as moving_objects
from lenssim.rendering import engine_log
from lenssim.rendering.renderer import Renderer
from lenssim.rendering.samplers import resolve as resolve_sampler
from lenssim.scene.instances import Instance, object_instances, with_base
from lenssim.scene.keys import RENDER_FIELDS
from lenssim.scene.settings import check_aovs

if TYPE_CHECKING:
    from concurrent.futures import Future, ThreadPoolExecutor

    from lenssim.base.stage import RenderRequest
    from lenssim.base.timings import FrameClock
    from lenssim.camera.model import Camera
    from lenssim.rendering.renderer import Renderer
    from lenssim.scene.loader import Scene
    from lenssim.scene.settings import RenderSettings


def with_settings(
    scene: Scene,
    *,
    spp: int | None = None,
    seed: int | None = None,
    variant: str | None = None,
    camera: Camera | None = None,
    depth: bool | None = None,
    aovs: Sequence[str] | None = None,
) -> Scene:
    """``scene`` with the render settings and camera given (None: the scene's own), each checked as
    its scene key is (``render.spp``, ``render.seed``, ``render.variant``, ``render.depth_map``,
    ``render.aovs``): the scene ``lenssim render --spp … --seed … --variant … --depth --aovs …``
    renders. ``scene`` is not changed."""

    given = {"spp": spp, "seed": seed, "variant": variant, "depth_map": depth}
    changes = {
        key: check_value(flag_source(key), f"render.{key}", value, RENDER_FIELDS[key])
        for key, value in given.items()
        if value is not None
    }
    if aovs is not None:
        changes["aovs"] = check_aovs(flag_source("aovs"), "render.aovs", list(aovs))
        if changes["aovs"] and "exr" not in scene.render.outputs:
            raise ConfigError(
                scene.source, "render.outputs", "must include 'exr' with render.aovs (they are the EXR's layers)"
            )
    if not changes and camera is None:
        return scene
    out = dataclasses.replace(scene, render=dataclasses.replace(scene.render, **changes)) if changes else scene
    return dataclasses.replace(out, camera=camera) if camera is not None else out


def flag_source(key: str) -> str:
    """The name an API argument's error is given under (as the CLI flag that sets the key)."""
    return {"spp": "--spp", "seed": "--seed", "variant": "--variant", "depth_map": "--depth", "aovs": "--aovs"}[key]


def render(
    scene: Scene,
    *,
    spp: int | None = None,
    seed: int | None = None,
    variant: str | None = None,
    camera: Camera | None = None,
    depth: bool | None = None,
    stages: str | Sequence[str] = "all",
    renderer: Renderer | None = None,
    aovs: Sequence[str] | None = None,
) -> FrameResult:
    """The frame ``lenssim render`` writes for ``scene``, in memory (a :class:`~lenssim.frame.result.FrameResult`):
    the same image bit for bit (same seed, spp and variant), the same truth apart from the file
    names and the timings, and the depth, electrons, raw and preview planes where the scene asks
    for them. ``spp``, ``seed``, ``variant``, ``camera``, ``depth`` replace the scene's (as
    ``--spp``, ``--seed``, ``--variant``, ``--depth`` and a moved camera would); ``stages``:
    ``"all"`` (every stage the scene asks for), ``"none"`` (the radiance the renderer made, before
    the lens and sensor stages) or a list of stage names (:func:`lenssim.frame.stage_registry.registered_names`).
    ``renderer``: a :class:`~lenssim.rendering.renderer.Renderer` to reuse when it accepts the scene.
    ``aovs``: the per-pixel planes to make (``render.aovs``, ``--aovs``; :mod:`lenssim.frame.aovs`),
    returned as the result's ``aovs``."""
    scene = with_settings(scene, spp=spp, seed=seed, variant=variant, camera=camera, depth=depth, aovs=aovs)
    return render_frame(scene, renderer, stages=stages)


def render_frame(
    scene: Scene, renderer: Renderer | None = None, *, batch: dict | None = None, stages: str | Sequence[str] = "all"
) -> FrameResult:
    """Render one frame of ``scene`` through its stages (:mod:`lenssim.base.stage`).

    1. the stages the scene asks for (:func:`lenssim.frame.stage_registry.stages_for`: the lens's, then the
       sensor), checked before anything renders;
    2. their plans, one :class:`~lenssim.base.stage.RenderRequest`: the camera, spp, per-channel
       passes and ray hooks the renderer is to use (default: the scene's camera, directly);
    3. the render (:func:`render_request`), then each stage's image step in list order;
    4. the depth map (``render.depth_map``) and the other per-pixel planes (``render.aovs``,
       :mod:`lenssim.frame.aovs`) along the stages' chief rays (the camera's own without), from one
       chief-ray pass;
    5. the truth (:func:`lenssim.frame.truth.build_truth`) from the scene, the camera, the run and the
       stages' entries.

    ``renderer`` (a :class:`lenssim.rendering.renderer.Renderer` whose loaded geometry matches, see
    ``Renderer.accepts``) is reused when given, so many frames share one loaded scene.
    ``stages``: which of the scene's stages run (:func:`lenssim.frame.stage_registry.stages_for`): ``"all"``,
    ``"none"`` or a list of names; the truth's ``render.stages`` lists those that ran.
    ``batch`` ({"index", "name", "params"}): a batch frame; its truth has no wall time and no
    timings (the manifest keeps them, so the same seed gives the same bytes) and ends with this
    ``batch`` entry. Where the time went (:mod:`lenssim.base.timings`: load, compile, render, lens,
    sensor) is the result's ``timings_s`` and, outside a batch, the truth's ``render.timings_s``.
    Returns a :class:`lenssim.frame.result.FrameResult`.
    """

    clock = FrameClock()
    try:
        return _render_frame(scene, renderer, batch, clock, stages)
    finally:
        clock.stop()


def _render_frame(
    scene: Scene, renderer: Renderer | None, batch: dict | None, clock: FrameClock, which: str | Sequence[str]
) -> FrameResult:

    stages = stages_for(scene, which)  # the stages' checks, before anything loads or renders
    flow_planes.check_flow(scene.source, scene)
    if renderer is None or not renderer.accepts(scene):
        renderer = Renderer(scene)
    renderer.use(scene)  # its object and light values (positions, colours, strengths), set in place
    clock.lap("load")
    camera, settings = scene.camera, scene.render
    request = RenderRequest(camera=camera, spp=settings.spp, seed=settings.seed)
    ctx = FrameContext(scene=scene, renderer=renderer, camera=camera, request=request, seed=settings.seed)
    for stage in stages:
        stage.plan(request, ctx)
    image, taken = render_request(renderer, scene, request)
    taken *= request.rendered_per_output_pixel
    clock.lap("render")
    for stage in stages:
        if stage.has_image_step:
            image = stage.apply(image if stage.accepts_device else _host(image), ctx)
            clock.lap(stage.timing_key)
    image = _host(image)
    if ctx.valid is not None and ctx.preview is not None:  # outside a wide lens's image circle: black
        ctx.preview[~ctx.valid] = 0
    clock.lap("render")  # a device image's copy to the host
    depth = through = aovs = instances = object_parts = None
    planes = settings.planes  # render.aovs, and depth with depth_map = true
    if planes:
        rays = origins = None
        for stage in stages:
            found = stage.chief_rays(ctx)
            if found is not None:
                rays, through = found
        if rays is None and camera.lens_system is not None:  # the prescription's own chief rays
            origins, rays = camera_chief_rays(camera)
            through = THROUGH_LENS_SYSTEM
        shape_ids = None
        wants_flow = "flow" in planes
        movers = moving_objects.moving(scene)
        if "instance" in planes or "class" in planes or (wants_flow and movers):
            instances = _instances(scene, renderer)
            shape_ids = {inst.shape_key: (inst.id, inst.class_id) for inst in instances}
        wanted = aov_planes.renderer_planes(planes)
        # the surface points (and which object moves them) the flow follows: an ideal camera's
        # stay on the device (flow_planes.device_points), others are the ray_point plane
        flow_on_device = wants_flow and flow_planes.on_device(renderer, camera, rays, origins)
        if wants_flow:
            flow_needs = (*(() if flow_on_device else ("ray_point",)), *(("instance",) if movers else ()))
            wanted += tuple(p for p in flow_needs if p not in wanted)
        # a moving camera's rays leave it where it was at each pixel's time; moving objects stand
        # where they are at the frame's reference time under a global shutter, and at each pixel's
        # own time under a rolling one (each traced with its rays shifted: flow_planes.moving_parts)
        poses = flow_planes.chief_pixel_poses(camera)
        object_parts = flow_planes.moving_parts(renderer, scene, camera) if movers else None
        motion = flow_planes.chief_motion(object_parts, camera)
        at_reference = flow_planes.reference_pose(camera)[0] if movers and object_parts is None else None
        with flow_planes.objects_at(renderer, scene, at_reference):
            chief = flow_planes.chief_camera(camera)
            made = (
                renderer.chief_ray_planes(chief, rays, wanted, shape_ids, poses, origins, motion=motion)
                if wanted
                else {}
            )
            surface = (
                flow_planes.device_points(renderer, camera, object_parts) if flow_on_device else made.get("ray_point")
            )
        depth = made.get("depth")
        if settings.aovs and set(planes) != {"depth"}:  # depth alone is the depth map as it always was
            aovs = aov_planes.frame_aovs(made, planes, ctx.valid, (camera.height, camera.width))
        asked_filtered = tuple(name for name in planes if name in FILTERED)
        if asked_filtered and aovs is not None:  # the frame's request once more, with the planes integrator
            aovs.update(filtered_planes(renderer, scene, request, stages, ctx, asked_filtered, render_request))
    clock.lap("render")
    wall = clock.elapsed()
    timings = clock.stop()
    renderer.frames_rendered += 1
    engine_lines = engine_log.take()  # what Mitsuba and Dr.Jit said since the last frame
    # the sampler kind is the one for the scene's spp (the warp's ideal render may use another:
    # spp 2 at ss 2 renders 1 stratified sample per ideal pixel)
    run = renderer.run_info(
        settings.spp,
        settings.seed,
        resolve_sampler(settings.sampler, settings.spp),
        taken,
        image.shape[2],
        None if batch is not None else wall,
    )
    run = dataclasses.replace(run, stages=tuple(stage.name for stage in stages))
    if batch is None:  # a batch frame's truth has no timings or engine lines (the manifest keeps them)
        run = dataclasses.replace(run, timings_s=timings, engine_log=tuple(engine_lines) or None)
    lens_ran = which == "all" or any(stage.applies_lens_table for stage in stages)
    truth = build_truth(
        scene,
        camera,
        run,
        depth=depth_entry(through, along_ray=camera.depth_along_ray) if depth is not None else None,
        aovs=aov_planes.aovs_truth(planes, through) if aovs is not None else None,
        instances=instances if ("instance" in planes or "class" in planes) else None,
        lens=scene.lens if lens_ran else None,
        parts=[stage.truth(ctx) for stage in stages],
        batch=batch,
    )
    if aovs is not None and "flow" in planes:  # after the truth: it projects through the truth's lens
        t_flow = time.perf_counter()
        velocities = flow_planes.object_velocities(scene, instances or (), made.get("instance"))
        flows, entries = flow_planes.frame_flow(scene, renderer, camera, truth, surface, velocities, object_parts)
        aovs.update(flows)
        for key, more in entries.items():
            truth["aovs"][key].update(more)
        spent = time.perf_counter() - t_flow  # charged to the render, as the other chief-ray planes
        wall, timings = wall + spent, {**timings, "render": timings.get("render", 0.0) + spent}
        if isinstance(truth["render"].get("timings_s"), dict):
            truth["render"]["timings_s"] = timings
        if truth["render"].get("wall_time_s") is not None:
            truth["render"]["wall_time_s"] = wall
    extra = {k: v for stage in stages for k, v in (stage.extra_exr or {}).items()}
    dng = dng_spec(scene, truth["sensor"]["frame"]) if ctx.raw is not None else None
    if dng is not None:
        truth["dng"] = dng.to_truth()
    return FrameResult(
        image=image,
        truth=truth,
        depth=depth,
        electrons=ctx.electrons,
        raw=ctx.raw,
        preview=ctx.preview,
        valid=ctx.valid,
        wall_time_s=wall,
        timings_s=timings,
        extra_exr=extra or None,
        engine_log=engine_lines or None,
        aovs=aovs,
        dng=dng,
    )


def _instances(scene: Scene, renderer: Renderer) -> tuple[Instance, ...]:
    """The scene's instances (:mod:`lenssim.scene.instances`): its objects', then its base XML's shapes."""
    base = [key for key in renderer.shape_keys() if key.startswith("base_shape_")]
    return with_base(scene.source, object_instances(scene.source, scene.objects), base)


def render_request(renderer: Renderer, scene: Scene, request: RenderRequest, integrator: Any = None) -> tuple[Any, int]:
    """Render what the stages asked for: one render, or one per channel pass (each keeps its
    channel); returns (image, samples taken per rendered pixel, as the sampler reported): the image
    (H, W, C) float32 numpy, or the Dr.Jit tensor with ``request.device`` (one render).
    Moving objects: the mean of the sub-frames (:mod:`lenssim.motion.objects`). ``integrator``:
    another than the scene's (the filtered planes'; one render, no channel passes)."""

    if moving_objects.moving(scene):
        return _render_sub_frames(renderer, scene, request, integrator)
    return _render_request(renderer, scene, request, integrator)


def _render_sub_frames(
    renderer: Renderer, scene: Scene, request: RenderRequest, integrator: Any = None
) -> tuple[np.ndarray, int]:

    parts = moving_objects.sub_frames(scene, request.camera)
    spp = max(1, round(request.spp / len(parts)))
    acc = None
    taken = 0
    for k, (scene_k, camera_k) in enumerate(parts):
        renderer.reload(scene_k)
        sub = dataclasses.replace(
            request, camera=camera_k, spp=spp, seed=(request.seed + 7919 * k) % 2**31, device=False
        )
        image, taken_k = _render_request(renderer, scene_k, sub, integrator)
        image = _host(image).astype(np.float64)
        taken += taken_k
        acc = image if acc is None else acc + image
    renderer.reload(scene)  # the loaded geometry the renderer's key describes
    assert acc is not None  # parts is not empty (its length divides the spp above)
    # global: each sub-frame is its slice's image (the mean); rolling: each already carries
    # slice / exposure inside its lines' windows (the sum)
    rolling = request.camera.shutter.kind == "rolling"
    return (acc if rolling else acc / len(parts)).astype(np.float32), taken


def _render_request(
    renderer: Renderer, scene: Scene, request: RenderRequest, integrator: Any = None
) -> tuple[Any, int]:
    lens_rays = request.lens_rays
    frame = request.frame  # the lens model's radius is normalised by the frame, not its margin
    frame_size = (frame.width, frame.height)
    if request.channel_passes is None or integrator is not None:
        image = renderer.render_radiance(
            request.camera,
            request.spp,
            request.seed,
            lens_rays=None if lens_rays is None else (lens_rays, 1, frame_size),
            device=request.device,
            stop=request.stop,
            scene=scene,
            readout=request.readout,
            integrator=integrator,
        )
        return image, renderer.last_sample_count
    planes = []
    for p in request.channel_passes:  # each channel's samples come from its own pass
        cam = dataclasses.replace(request.camera, **p.camera_changes) if p.camera_changes else request.camera
        img = renderer.render_radiance(
            cam,
            request.spp,
            p.seed,
            lens_rays=None if lens_rays is None else (lens_rays, p.channel, frame_size),
            stop=request.stop,
            scene=scene,
            readout=request.readout,
        )
        planes.append(img[..., p.channel])
    return np.stack(planes, axis=-1).astype(np.float32), renderer.last_sample_count


def _host(image: Any) -> np.ndarray:
    """A Dr.Jit tensor copied to a float32 numpy array; numpy arrays as they are."""
    return image if isinstance(image, np.ndarray) else np.array(image, dtype=np.float32)


def write_outputs(
    frame: FrameResult, out_dir: str | os.PathLike[str], basename: str, settings: RenderSettings | None = None
) -> list[Path]:
    """Write a :class:`~lenssim.frame.result.FrameResult`'s files: ``<basename>.exr`` and/or ``.png``
    as ``settings`` (the scene's :class:`~lenssim.scene.settings.RenderSettings`: ``outputs``,
    ``exr_compression``; default EXR and PNG, ZIP) asks, the sensor's raw files
    (``<basename>_raw.png`` for ≤ 16-bit DN, ``<basename>_raw.tiff``, and ``<basename>.dng`` when the
    outputs name ``dng``: :class:`lenssim.sensor.dng.DngSpec`), and ``<basename>.json``
    (the truth plus ``files``); returns the paths. ``basename`` must be a plain file stem
    (checked again here, so no name can place a file outside ``out_dir``).

    The EXR holds RGB (or Y), Z (the depth map), the sensor's electrons
    (:func:`lenssim.base.exr.electrons_channels`) and ``valid`` (a wide lens's image circle), and the
    camera and truth in its header (:func:`lenssim.base.exr.exr_attributes`); the PNG shows the sensor's preview
    when there is one, else the radiance's.

    The files are one set (:func:`lenssim.base.atomic.file_set`): all are written under temporary
    names and renamed into place only when every one is complete, the JSON last; after a
    failure no file of this set is there under its final name (an older complete set stays
    when the failure came before the renames). A refused write (full disk,
    read-only file system) raises :class:`lenssim.base.errors.OutputError` naming the file.

    The seconds spent writing the image files (all but the JSON) become the frame's
    ``timings_s["write"]`` and, when the truth has ``render.timings_s``, its ``write`` in the JSON."""
    check_file_stem(basename, None, "output name")
    with file_set():
        return _write_frame_files(frame, Path(out_dir), basename, settings)


def _write_frame_files(frame: FrameResult, out_dir: Path, basename: str, settings: RenderSettings | None) -> list[Path]:
    formats = ("exr", "png") if settings is None else settings.outputs
    codec = "zip" if settings is None else settings.exr_compression
    zip_level = DEFAULT_ZIP_LEVEL if settings is None else settings.exr_zip_level
    image = frame.image
    written: list[Path] = []
    extra = frame.extra_exr or {}
    if extra:  # the truth names each extra file (relative to the frame's folder) where its stage asks
        frame = dataclasses.replace(frame, truth=_with_names(frame.truth, extra, basename))
    t_write = time.perf_counter()
    # the PNGs' deflate (zlib releases the GIL) runs on a helper thread while the EXR is written;
    # the files are still written one after another in this order, so which file a full disk
    # stops at, and the set's renames, stay as they were
    preview = frame.preview
    png_bytes: Future[bytes] | _Now | None = None
    raw_png_bytes: Future[bytes] | _Now | None = None
    if "png" in formats:
        png_bytes = _encode_later(lambda: png_encode(preview if preview is not None else preview_8bit(image)))
    raw = frame.raw
    raw_files = raw is not None and raw.dtype.kind in "ui"  # float DN (quantisation off) has no raw file
    if raw_files:
        assert raw is not None  # raw_files: integer DN
        if raw.dtype.itemsize <= 2:
            raw_png_bytes = _encode_later(lambda: png_encode(check_dn(raw, 16).astype(np.uint16)))
    if "exr" in formats:
        exr_path = out_dir / f"{basename}.exr"
        channels = {"RGB": image} if image.shape[2] == 3 else {"Y": image[..., 0]}
        if frame.depth is not None:
            channels["Z"] = frame.depth
        if frame.electrons is not None:
            channels.update(electrons_channels(frame.electrons))
        valid = frame.valid if frame.valid is not None else (frame.aovs or {}).get("valid")
        if valid is not None:
            channels["valid"] = valid.astype(np.float32)
        if frame.aovs:
            channels.update(aov_planes.exr_channels(frame.aovs))
        write_exr(exr_path, channels, exr_attributes(frame.truth), codec, zip_level=zip_level)
        written.append(exr_path)
    if png_bytes is not None:
        png_path = out_dir / f"{basename}.png"
        write_bytes(png_path, png_bytes.result())
        written.append(png_path)
    for suffix, (planes, _) in extra.items():
        path = out_dir / f"{basename}_{suffix}.exr"
        write_exr(path, planes, None, codec, zip_level=zip_level)
        written.append(path)
    if raw_files:
        assert raw is not None  # raw_files: integer DN
        if raw_png_bytes is not None:
            write_bytes(out_dir / f"{basename}_raw.png", raw_png_bytes.result())
            written.append(out_dir / f"{basename}_raw.png")
        write_raw_tiff(out_dir / f"{basename}_raw.tiff", raw)
        written.append(out_dir / f"{basename}_raw.tiff")
        if "dng" in formats and frame.dng is not None:
            frame.dng.write(out_dir / f"{basename}.dng", raw)
            written.append(out_dir / f"{basename}.dng")
    json_path = out_dir / f"{basename}.json"
    truth = dict(frame.truth)
    truth["files"] = {
        (
            p.suffix.lstrip(".") if p.stem == basename else p.stem[len(basename) + 1 :] + p.suffix.replace(".", "_")
        ): p.name
        for p in written
    }
    write_s = time.perf_counter() - t_write
    if frame.timings_s is not None:
        frame.timings_s["write"] = write_s
    render = truth.get("render")
    if isinstance(render, dict) and isinstance(render.get("timings_s"), dict):
        truth["render"] = {**render, "timings_s": {**render["timings_s"], "write": write_s}}
    write_json(json_path, truth)
    written.append(json_path)
    return written


_ENCODE_POOL: ThreadPoolExecutor | None = None


class _Now:
    """An encode done on the calling thread, with the interface of a future."""

    def __init__(self, fn: Callable[[], bytes]) -> None:
        self._fn = fn

    def result(self) -> bytes:
        return self._fn()


def _encode_later(fn: Callable[[], bytes]) -> Future[bytes] | _Now:
    """``fn`` (bytes of an image file) on the encode thread, or on the caller's at its ``result()``
    with ``LENSSIM_WRITE_THREAD=0``; its error is raised by ``result()``."""
    if os.environ.get("LENSSIM_WRITE_THREAD") == "0":
        return _Now(fn)
    global _ENCODE_POOL
    if _ENCODE_POOL is None:
        import concurrent.futures

        _ENCODE_POOL = concurrent.futures.ThreadPoolExecutor(max_workers=2, thread_name_prefix="lenssim-encode")
    return _ENCODE_POOL.submit(fn)


def _with_names(truth: dict, extra: dict, basename: str) -> dict:
    """``truth`` with each extra EXR's file name at its stage's key path (e.g. diffraction.psf_file)."""

    for suffix, (_, key_path) in extra.items():
        if key_path:
            part: str | dict[str, Any] = f"{basename}_{suffix}.exr"
            for key in reversed(key_path):
                part = {key: part}
            assert isinstance(part, dict)  # key_path is not empty
            truth = merged(truth, part)
    return truth


def render_to_files(
    scene: Scene, out_dir: str | os.PathLike[str], renderer: Renderer | None = None, basename: str | None = None
) -> dict[str, Any]:
    """Render ``scene`` (all stages) and write its files; returns files, truth and the frame."""
    result = render_frame(scene, renderer=renderer)
    files = write_outputs(result, Path(out_dir), basename or scene.name, scene.render)
    return {"files": files, "truth": result.truth, "result": result}
