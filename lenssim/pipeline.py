"""From a scene to its output files: render → (lens passes) → (sensor) → EXR/PNG/JSON.

Shared by ``lenssim render`` and the tools built on it; one :class:`Renderer` can be
passed in so many frames reuse one loaded scene.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from lenssim import io
from lenssim.atomic import file_set
from lenssim.errors import ConfigError
from lenssim.names import check_file_stem


def exr_attributes(truth: dict) -> dict:
    """Camera matrices (and the truth minus timings) as EXR header attributes.

    ``K`` (m33f), ``R`` (m33f), ``t`` (v3f) in the OpenCV frame (X_cam = R·X_world + t);
    ``worldToCamera`` (m44f), OpenEXR's standard attribute as OpenEXR defines it (y up,
    Imath's row-vector layout: :func:`lenssim.camera.frames.openexr_world_to_camera`);
    ``P`` and ``lenssim_truth`` as JSON strings. Wall times are left out so the same seed
    gives byte-identical files.
    """
    from lenssim.camera.frames import openexr_world_to_camera

    cam = truth["camera"]
    stable = copy.deepcopy(truth)
    stable.get("render", {}).pop("wall_time_s", None)
    return {
        "K": np.asarray(cam["K"]),
        "R": np.asarray(cam["R"]),
        "t": np.asarray(cam["t"]),
        "worldToCamera": openexr_world_to_camera(cam["R"], cam["t"]),
        "P": json.dumps(cam["P"]),
        "lenssim_camera_model": cam["model"],
        "lenssim_truth": json.dumps(io._jsonable(stable), sort_keys=True),
    }


def render_frame(scene, renderer=None):
    """Render one frame of ``scene`` through its lens and sensor passes.

    1. the ideal image: rendered directly when the scene has no ``[lens]`` (or an identity
       one); otherwise an overscanned, supersampled ideal image (``lens.warp.overscan``), at
       the same total number of samples (spp / ss² per ideal pixel), once per channel when
       the lens has axial chromatic aberration (each channel through its own thin lens);
    2. the lens warp (distortion ∘ lateral CA, vignetting; ``lens.warp.apply_lens``);
    3. the sensor (``[sensor]``): radiance → electrons → raw DN, preview.

    ``renderer`` (a :class:`lenssim.renderer.Renderer` whose loaded geometry matches, see
    ``Renderer.accepts``) is reused when given, so many frames share one loaded scene.
    """
    from lenssim.renderer import Renderer

    if renderer is None or not renderer.accepts(scene):
        renderer = Renderer(scene)
    renderer.use(scene)  # its object and light values (positions, colours, strengths), set in place
    lens = scene.lens
    stop = _mechanical_stop(scene)  # mechanical vignetting of a thin lens: clip its rays, exactly
    rest = dataclasses.replace(lens, mechanical=None) if stop else lens
    if lens is None or rest.is_identity:
        result = renderer.render_scene(scene, stop=stop)
        result.extra = {}
        if lens is not None:
            result.truth["lens"] = _lens_truth(scene, lens)
    else:
        result = _render_through_lens(renderer, scene, rest, stop)
        result.truth["lens"]["vignetting"] = lens.to_truth()["vignetting"]  # the full lens, stop included
    if stop:
        result.truth["lens"]["vignetting"]["mechanical"]["method"] = (
            "exact: the thin lens's rays are clipped where they cross the stop plane")
    if scene.sensor is not None:
        _apply_sensor(result, scene)
    result.extra["outputs"] = scene.render.outputs
    result.extra["exr_compression"] = scene.render.exr_compression
    return result


def _mechanical_stop(scene):
    """(stop radius, stop distance) in m when the lens asks for mechanical vignetting of a thin lens."""
    lens, camera = scene.lens, scene.camera
    if lens is None or lens.mechanical is None or camera.model != "thinlens":
        return None
    return 0.5 * lens.mechanical.stop_diameter, lens.mechanical.stop_distance


def _render_through_lens(renderer, scene, lens, stop=None):
    from lenssim.lens import warp

    t0 = time.perf_counter()
    camera = scene.camera
    if camera.is_affine:
        raise ConfigError(scene.source, "lens", f"lens effects need a perspective camera (model is {camera.model!r})")
    size = (camera.width, camera.height)
    if lens.mode == "rays":
        return _render_lens_rays(renderer, scene, lens, size, t0, stop)
    K_ideal, (wi, hi) = _overscan_cached(camera.K, size, lens, scene.source)
    ss = lens.supersample
    spp = scene.render.spp
    spp_ideal = max(1, int(round(spp / (ss * ss))))
    ideal_camera = dataclasses.replace(camera, K=K_ideal, width=wi, height=hi)
    channels_info = None
    if lens.axial is not None:
        if camera.model != "thinlens":
            raise ConfigError(scene.source, "lens.chromatic", "axial chromatic aberration needs the thinlens model")
        from lenssim.lens.chromatic import axial_channels

        a = lens.axial
        chans = axial_channels(camera.focal_length_m, camera.focus_distance_m, camera.f_number, a.n_d, a.V_d,
                               a.wavelengths, a.focus_channel)
        planes = []
        for c, ch in enumerate(chans):
            cam_c = dataclasses.replace(ideal_camera, focus_distance_m=min(ch.focus_distance, 1e7),
                                        aperture_diameter_m=2.0 * ch.aperture_radius)
            # independent sample streams per channel (seed + c), as three separate exposures would be
            img = renderer.render_radiance(cam_c, spp_ideal, (scene.render.seed + c) % 2**31, stop=stop)
            planes.append(img[..., c])
        ideal = np.stack(planes, axis=-1).astype(np.float32)
        channels_info = [{"wavelength_m": ch.wavelength, "refractive_index": ch.n, "focal_length_m": ch.focal_length,
                          "sensor_distance_m": ch.sensor_distance,
                          "focus_distance_m": None if math.isinf(ch.focus_distance) else ch.focus_distance,
                          "aperture_diameter_m": 2.0 * ch.aperture_radius} for ch in chans]
    else:
        ideal = renderer.render_radiance(ideal_camera, spp_ideal, scene.render.seed, device=True, stop=stop)
    image = warp.apply_lens(ideal, K_ideal, camera.K, size, lens,
                            aperture_radius=camera.lens_radius_m or None,
                            object_distance=camera.focus_distance_m or math.inf)
    # the truth of the frame, built as for a direct render of the output camera
    result = _nominal_result(renderer, scene, image)
    _depth_through_lens(renderer, scene, lens, result)
    lens_truth = _lens_truth(scene, lens, {"ideal_render": {"K": K_ideal.tolist(), "image_size": [wi, hi],
                                                            "supersample": ss, "spp_per_ideal_pixel": spp_ideal}})
    if channels_info:
        lens_truth["chromatic"]["channels"] = channels_info
    result.truth["lens"] = lens_truth
    result.truth["render"]["spp"] = spp_ideal * ss * ss
    result.truth["render"]["wall_time_s"] = time.perf_counter() - t0
    return result


def _nominal_result(renderer, scene, image):
    """The frame as a direct render of the output camera would record it (spp as asked)."""
    from lenssim.frame import FrameResult
    from lenssim.renderer import sampler_kind
    from lenssim.truth import build_truth

    renderer.use(scene)
    renderer.frames_rendered += 1
    spp = scene.render.spp
    run = renderer.run_info(spp, scene.render.seed, sampler_kind(scene.render.sampler, spp), spp, image.shape[2], 0.0)
    result = FrameResult(image=image, truth=build_truth(scene, scene.camera, run))
    result.extra = {}
    return result


_OVERSCAN_CACHE: dict = {}


def _overscan_cached(K, size, lens, source):
    """:func:`lenssim.lens.warp.overscan` (with its fold checks), once per (K, size, lens)."""
    from lenssim.lens import warp

    key = (np.asarray(K, np.float64).tobytes(), tuple(size), lens)
    hit = _OVERSCAN_CACHE.get(key)
    if hit is None:
        hit = warp.overscan(K, size, lens, source=source)
        if len(_OVERSCAN_CACHE) > 16:
            _OVERSCAN_CACHE.clear()
        _OVERSCAN_CACHE[key] = hit
    return hit[0].copy(), hit[1]


def _depth_through_lens(renderer, scene, lens, result) -> None:
    """The depth map along each pixel centre's chief ray through the lens (green channel)."""
    if not scene.render.depth_map:
        return
    from lenssim.lens import warp

    camera = scene.camera
    v, u = np.mgrid[0:camera.height, 0:camera.width].astype(np.float64)
    rays = warp.unproject_pixels(np.stack([u.ravel(), v.ravel()], -1), camera.K, (camera.width, camera.height), lens, 1)
    result.depth = renderer.depth_map(camera, rays_camera=rays)
    result.truth["depth"] = {"channel": "Z", "unit": "m", "definition": "camera-space z of the surface hit by the "
                             "chief ray through the pixel centre (through the lens distortion, green); inf: no surface"}


def _lens_truth(scene, lens, extra=None) -> dict:
    out = lens.to_truth()
    out["config"] = scene.raw.get("lens")
    out.update(extra or {})
    return out


def _render_lens_rays(renderer, scene, lens, size, t0, stop=None):
    """Ray-space lens mode: each sample is traced along the inverse lens model; no resampling.

    One render when all channels share one geometry, else one per channel (lateral CA),
    each keeping its own channel. Axial CA needs the warp mode's per-channel thin lenses.
    """
    camera = scene.camera
    if lens.axial is not None:
        raise ConfigError(scene.source, "lens.mode", 'axial chromatic aberration needs mode = "warp"')
    lens.validate_for_camera(camera.K, size, scene.source)  # the fold checks (no overscan limit: no ideal image)
    spp, seed = scene.render.spp, scene.render.seed
    if lens.tca is not None and not lens.tca.is_identity:
        planes = [renderer.render_radiance(camera, spp, (seed + c) % 2**31, lens_rays=(lens, c), stop=stop)[..., c]
                  for c in range(3)]
        image = np.stack(planes, axis=-1).astype(np.float32)
    else:
        image = renderer.render_radiance(camera, spp, seed, lens_rays=(lens, 1), stop=stop)
    result = _nominal_result(renderer, scene, image)
    _depth_through_lens(renderer, scene, lens, result)
    result.truth["lens"] = _lens_truth(scene, lens)
    result.truth["render"]["wall_time_s"] = time.perf_counter() - t0
    return result


def _apply_sensor(result, scene) -> None:
    from lenssim.camera import thinlens
    from lenssim.sensor.io import write_raw_png, write_raw_tiff
    from lenssim.sensor.pipeline import Optics, simulate

    camera, cfg = scene.camera, scene.sensor
    if not camera.f_number:
        raise ConfigError(scene.source, "camera.f_number", "is required with a [sensor] (the camera equation "
                                                           "needs the f-number; a pinhole's is its aperture ratio)")
    m = thinlens.magnification(camera.focal_length_m, camera.focus_distance_m) if camera.model == "thinlens" else 0.0
    spectral = scene.render.spectral
    frame = simulate(result.image, cfg, Optics(f_number=camera.f_number, magnification=m, spectral=spectral),
                     seed=scene.render.seed, frame_index=0)
    name = scene.name
    result.extra["sensor_frame"] = frame
    result.extra.setdefault("exr_channels", {})["electrons"] = frame.electrons if frame.electrons.ndim == 2 \
        else frame.electrons.mean(axis=2)
    if frame.preview is not None:
        result.extra["preview_u8"] = frame.preview
    writers = result.extra.setdefault("writers", [])
    if frame.dn.dtype.kind in "ui":
        if frame.dn.dtype.itemsize <= 2:
            writers.append((f"{name}_raw.png", lambda p, dn=frame.dn: write_raw_png(p, dn)))
        writers.append((f"{name}_raw.tiff", lambda p, dn=frame.dn: write_raw_tiff(p, dn)))
    if spectral:
        result.truth["channels"] = ["RGB"[i] if cfg.is_colour else "Y" for i in range(result.image.shape[2])]
        result.truth["radiance_unit"] = ("detected-photon radiance per sensor colour, e⁻·s⁻¹·m⁻²·sr⁻¹ "
                                         "(specfilm with QE·T·λ/(hc))")
    result.truth["sensor"] = {**cfg.to_truth(), "frame": frame.stats,
                              "raw_encoding": "value = DN (no scaling); CFA pattern at pixel (0,0) as sensor.cfa"}


def write_outputs(result, out_dir: Path, basename: str) -> list[Path]:
    """Write ``<basename>.exr`` and/or ``.png`` (the scene's ``render.outputs``, EXR codec
    ``render.exr_compression``; kept in ``result.extra`` by :func:`render_frame`), any sensor
    raw files, and ``<basename>.json``; returns the paths. ``basename`` must be a plain file
    stem (checked again here, so no name can place a file outside ``out_dir``).

    The files are one set (:func:`lenssim.atomic.file_set`): all are written under temporary
    names and renamed into place only when every one is complete, the JSON last; after a
    failure no file of this set is there under its final name (an older complete set stays
    when the failure came before the renames). A refused write (full disk,
    read-only file system) raises :class:`lenssim.errors.OutputError` naming the file."""
    check_file_stem(basename, None, "output name")
    with file_set():
        return _write_frame_files(result, Path(out_dir), basename)


def _write_frame_files(result, out_dir: Path, basename: str) -> list[Path]:
    formats = result.extra.get("outputs", ("exr", "png"))
    written = []
    if "exr" in formats:
        exr_path = out_dir / f"{basename}.exr"
        channels = {"RGB": result.image} if result.image.shape[2] == 3 else {"Y": result.image[..., 0]}
        if result.depth is not None:
            channels["Z"] = result.depth
        for name, arr in result.extra.get("exr_channels", {}).items():
            channels[name] = arr
        io.write_exr(exr_path, channels, exr_attributes(result.truth), result.extra.get("exr_compression", "zip"))
        written.append(exr_path)
    if "png" in formats:
        png_path = out_dir / f"{basename}.png"
        preview = result.extra.get("preview_u8")
        io.write_png(png_path, preview if preview is not None else io.preview_8bit(result.image))
        written.append(png_path)
    json_path = out_dir / f"{basename}.json"
    for path, writer in result.extra.get("writers", []):
        writer(out_dir / path)
        written.append(out_dir / path)
    truth = dict(result.truth)
    truth["files"] = {(p.suffix.lstrip(".") if p.stem == basename else p.stem[len(basename) + 1:] + p.suffix.replace(".", "_")):
                      p.name for p in written}
    io.write_json(json_path, truth)
    written.append(json_path)
    return written


def render_to_files(scene, out_dir: Path, renderer=None, basename: str | None = None) -> dict:
    """Render ``scene`` (all passes) and write its files; returns files, truth and the result."""
    result = render_frame(scene, renderer=renderer)
    files = write_outputs(result, Path(out_dir), basename or scene.name)
    return {"files": files, "truth": result.truth, "result": result}
