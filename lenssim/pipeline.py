"""From a scene to its output files: stages → render → image steps → truth → EXR/PNG/JSON.

:func:`render_frame` makes a :class:`~lenssim.frame.FrameResult` through the scene's frame
stages (:mod:`lenssim.stages`: the lens's, then the sensor); :func:`write_outputs` writes one
with the scene's render settings. Shared by ``lenssim render`` and the tools built on it; one
:class:`~lenssim.renderer.Renderer` can be passed in so many frames reuse one loaded scene.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from lenssim.formats.atomic import file_set, write_bytes
from lenssim.formats.exr import electrons_channels, exr_attributes, write_exr
from lenssim.formats.jsonfile import write_json
from lenssim.formats.png import encode as png_encode
from lenssim.formats.raw import check_dn, write_raw_tiff
from lenssim.formats.srgb import preview_8bit
from lenssim.frame import FrameResult
from lenssim.names import check_file_stem


def render_frame(scene, renderer=None, *, batch: dict | None = None):
    """Render one frame of ``scene`` through its stages (:mod:`lenssim.stages`).

    1. the stages the scene asks for (:func:`lenssim.stages.stages_for`: the lens's, then the
       sensor), checked before anything renders;
    2. their plans, one :class:`~lenssim.stages.RenderRequest`: the camera, spp, per-channel
       passes and ray hooks the renderer is to use (default: the scene's camera, directly);
    3. the render (:func:`render_request`), then each stage's image step in list order;
    4. the depth map (``render.depth_map``) along the stages' chief rays (the ideal ones without);
    5. the truth (:func:`lenssim.truth.build_truth`) from the scene, the camera, the run and the
       stages' entries.

    ``renderer`` (a :class:`lenssim.renderer.Renderer` whose loaded geometry matches, see
    ``Renderer.accepts``) is reused when given, so many frames share one loaded scene.
    ``batch`` ({"index", "name", "params"}): a batch frame; its truth has no wall time and no
    timings (the manifest keeps them, so the same seed gives the same bytes) and ends with this
    ``batch`` entry. Where the time went (:mod:`lenssim.timings`: load, compile, render, lens,
    sensor) is the result's ``timings_s`` and, outside a batch, the truth's ``render.timings_s``.
    Returns a :class:`lenssim.frame.FrameResult`.
    """
    from lenssim.timings import FrameClock

    clock = FrameClock()
    try:
        return _render_frame(scene, renderer, batch, clock)
    finally:
        clock.stop()


def _render_frame(scene, renderer, batch, clock):
    from lenssim.renderer import Renderer, sampler_kind
    from lenssim.stages import FrameContext, RenderRequest, stages_for
    from lenssim.truth import build_truth, depth_entry

    if renderer is None or not renderer.accepts(scene):
        renderer = Renderer(scene)
    renderer.use(scene)  # its object and light values (positions, colours, strengths), set in place
    clock.lap("load")
    stages = stages_for(scene)
    camera, settings = scene.camera, scene.render
    request = RenderRequest(camera=camera, spp=settings.spp, seed=settings.seed)
    ctx = FrameContext(scene=scene, renderer=renderer, camera=camera, request=request, seed=settings.seed)
    for stage in stages:
        stage.plan(request, ctx)
    image = render_request(renderer, scene, request)
    # kept as it was before the stages (the truth's bytes): a render the stages reshaped (ideal
    # camera, passes, lens rays) records the spp asked for as taken, a direct one what the sampler
    # reported; the sampler kind is the one for the scene's spp (the warp's ideal render may use
    # another: spp 2 at ss 2 renders 1 stratified sample per ideal pixel)
    direct = (request.camera is camera and request.spp == settings.spp and request.channel_passes is None
              and request.lens_rays is None)
    taken = renderer.last_sample_count if direct else settings.spp
    clock.lap("render")
    for stage in stages:
        if stage.has_image_step:
            image = stage.apply(image if stage.accepts_device else _host(image), ctx)
            clock.lap(stage.timing_key)
    image = _host(image)
    clock.lap("render")  # a device image's copy to the host
    depth = through = None
    if settings.depth_map:
        rays = None
        for stage in stages:
            found = stage.chief_rays(ctx)
            if found is not None:
                rays, through = found
        depth = renderer.depth_map(camera, rays_camera=rays)
    clock.lap("render")
    wall = clock.elapsed()
    timings = clock.stop()
    renderer.frames_rendered += 1
    run = renderer.run_info(settings.spp, settings.seed, sampler_kind(settings.sampler, settings.spp), taken,
                            image.shape[2], None if batch is not None else wall)
    if batch is None:  # a batch frame's truth has no timings (the manifest keeps them)
        run = dataclasses.replace(run, timings_s=timings)
    truth = build_truth(scene, camera, run, depth=depth_entry(through) if depth is not None else None,
                        lens=scene.lens, parts=[stage.truth(ctx) for stage in stages], batch=batch)
    extra = {k: v for stage in stages for k, v in (getattr(stage, "extra_exr", None) or {}).items()}
    return FrameResult(image=image, truth=truth, depth=depth, electrons=ctx.electrons, raw=ctx.raw,
                       preview=ctx.preview, wall_time_s=wall, timings_s=timings, extra_exr=extra or None)


def render_request(renderer, scene, request):
    """Render what the stages asked for: one render, or one per channel pass (each keeps its
    channel); (H, W, C) float32 numpy, or the Dr.Jit tensor with ``request.device`` (one render).
    Moving objects: the mean of the sub-frames (:mod:`lenssim.motion.objects`)."""
    from lenssim.motion import objects as moving_objects

    if moving_objects.moving(scene):
        return _render_sub_frames(renderer, scene, request)
    return _render_request(renderer, scene, request)


def _render_sub_frames(renderer, scene, request):
    from lenssim.motion import objects as moving_objects

    parts = moving_objects.sub_frames(scene, request.camera)
    spp = max(1, round(request.spp / len(parts)))
    acc = None
    for k, (scene_k, camera_k) in enumerate(parts):
        renderer.reload(scene_k)
        sub = dataclasses.replace(request, camera=camera_k, spp=spp, seed=(request.seed + 7919 * k) % 2**31,
                                  device=False)
        image = _host(_render_request(renderer, scene_k, sub)).astype(np.float64)
        acc = image if acc is None else acc + image
    renderer.reload(scene)  # the loaded geometry the renderer's key describes
    # global: each sub-frame is its slice's image (the mean); rolling: each already carries
    # slice / exposure inside its lines' windows (the sum)
    rolling = request.camera.shutter.kind == "rolling"
    return (acc if rolling else acc / len(parts)).astype(np.float32)


def _render_request(renderer, scene, request):
    lens_rays = request.lens_rays
    if request.channel_passes is None:
        return renderer.render_radiance(request.camera, request.spp, request.seed,
                                        lens_rays=None if lens_rays is None else (lens_rays, 1),
                                        device=request.device, stop=request.stop, scene=scene,
                                        readout=request.readout)
    planes = []
    for p in request.channel_passes:
        cam = dataclasses.replace(request.camera, **p.camera_changes) if p.camera_changes else request.camera
        img = renderer.render_radiance(cam, request.spp, p.seed,
                                       lens_rays=None if lens_rays is None else (lens_rays, p.channel),
                                       stop=request.stop, scene=scene, readout=request.readout)
        planes.append(img[..., p.channel])
    return np.stack(planes, axis=-1).astype(np.float32)


def _host(image):
    """A Dr.Jit tensor copied to a float32 numpy array; numpy arrays as they are."""
    return image if isinstance(image, np.ndarray) else np.array(image, dtype=np.float32)


def write_outputs(frame, out_dir: Path, basename: str, settings=None) -> list[Path]:
    """Write a :class:`~lenssim.frame.FrameResult`'s files: ``<basename>.exr`` and/or ``.png``
    as ``settings`` (the scene's :class:`~lenssim.scene.RenderSettings`: ``outputs``,
    ``exr_compression``; default EXR and PNG, ZIP) asks, the sensor's raw files
    (``<basename>_raw.png`` for ≤ 16-bit DN, ``<basename>_raw.tiff``), and ``<basename>.json``
    (the truth plus ``files``); returns the paths. ``basename`` must be a plain file stem
    (checked again here, so no name can place a file outside ``out_dir``).

    The EXR holds RGB (or Y), Z (the depth map) and the sensor's electrons (:func:`lenssim.formats.exr.electrons_channels`), and the
    camera and truth in its header (:func:`lenssim.formats.exr.exr_attributes`); the PNG shows the sensor's preview
    when there is one, else the radiance's.

    The files are one set (:func:`lenssim.formats.atomic.file_set`): all are written under temporary
    names and renamed into place only when every one is complete, the JSON last; after a
    failure no file of this set is there under its final name (an older complete set stays
    when the failure came before the renames). A refused write (full disk,
    read-only file system) raises :class:`lenssim.errors.OutputError` naming the file.

    The seconds spent writing the image files (all but the JSON) become the frame's
    ``timings_s["write"]`` and, when the truth has ``render.timings_s``, its ``write`` in the JSON."""
    check_file_stem(basename, None, "output name")
    with file_set():
        return _write_frame_files(frame, Path(out_dir), basename, settings)


def _write_frame_files(frame, out_dir: Path, basename: str, settings) -> list[Path]:
    formats = ("exr", "png") if settings is None else settings.outputs
    codec = "zip" if settings is None else settings.exr_compression
    image = frame.image
    written = []
    extra = frame.extra_exr or {}
    if extra:  # the truth names each extra file (relative to the frame's folder) where its stage asks
        frame = dataclasses.replace(frame, truth=_with_names(frame.truth, extra, basename))
    t_write = time.perf_counter()
    # the PNGs' deflate (zlib releases the GIL) runs on a helper thread while the EXR is written;
    # the files are still written one after another in this order, so which file a full disk
    # stops at, and the set's renames, stay as they were
    preview = frame.preview
    png_bytes = raw_png_bytes = None
    if "png" in formats:
        png_bytes = _encode_later(lambda: png_encode(preview if preview is not None else preview_8bit(image)))
    raw = frame.raw
    raw_files = raw is not None and raw.dtype.kind in "ui"  # float DN (quantisation off) has no raw file
    if raw_files and raw.dtype.itemsize <= 2:
        raw_png_bytes = _encode_later(lambda: png_encode(check_dn(raw, 16).astype(np.uint16)))
    if "exr" in formats:
        exr_path = out_dir / f"{basename}.exr"
        channels = {"RGB": image} if image.shape[2] == 3 else {"Y": image[..., 0]}
        if frame.depth is not None:
            channels["Z"] = frame.depth
        if frame.electrons is not None:
            channels.update(electrons_channels(frame.electrons))
        write_exr(exr_path, channels, exr_attributes(frame.truth), codec)
        written.append(exr_path)
    if png_bytes is not None:
        png_path = out_dir / f"{basename}.png"
        write_bytes(png_path, png_bytes.result())
        written.append(png_path)
    for suffix, (planes, _) in extra.items():
        path = out_dir / f"{basename}_{suffix}.exr"
        write_exr(path, planes, None, codec)
        written.append(path)
    if raw_files:
        if raw_png_bytes is not None:
            write_bytes(out_dir / f"{basename}_raw.png", raw_png_bytes.result())
            written.append(out_dir / f"{basename}_raw.png")
        write_raw_tiff(out_dir / f"{basename}_raw.tiff", raw)
        written.append(out_dir / f"{basename}_raw.tiff")
    json_path = out_dir / f"{basename}.json"
    truth = dict(frame.truth)
    truth["files"] = {(p.suffix.lstrip(".") if p.stem == basename else p.stem[len(basename) + 1:] + p.suffix.replace(".", "_")):
                      p.name for p in written}
    write_s = time.perf_counter() - t_write
    if frame.timings_s is not None:
        frame.timings_s["write"] = write_s
    render = truth.get("render")
    if isinstance(render, dict) and isinstance(render.get("timings_s"), dict):
        truth["render"] = {**render, "timings_s": {**render["timings_s"], "write": write_s}}
    write_json(json_path, truth)
    written.append(json_path)
    return written


_ENCODE_POOL = None


class _Now:
    """An encode done on the calling thread, with the interface of a future."""

    def __init__(self, fn):
        self._fn = fn

    def result(self):
        return self._fn()


def _encode_later(fn):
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
    from lenssim.truth import merged

    for suffix, (_, key_path) in extra.items():
        if key_path:
            part = f"{basename}_{suffix}.exr"
            for key in reversed(key_path):
                part = {key: part}
            truth = merged(truth, part)
    return truth


def render_to_files(scene, out_dir: Path, renderer=None, basename: str | None = None) -> dict:
    """Render ``scene`` (all stages) and write its files; returns files, truth and the frame."""
    result = render_frame(scene, renderer=renderer)
    files = write_outputs(result, Path(out_dir), basename or scene.name, scene.render)
    return {"files": files, "truth": result.truth, "result": result}
