"""The task a batch runs wherever it runs (this process, a pool process, a Dask worker).

:func:`render_chunk` renders a list of frames that share one geometry. Each process keeps
its loaded :class:`~lenssim.rendering.renderer.Renderer` objects (by geometry key) between chunks, so a
process loads each scene once and then only moves the camera and changes parameters: no
reload and no kernel recompile per frame.

The functions here call :func:`lenssim.base.llvm.configure_llvm` before anything imports
drjit, so a fresh Dask worker or pool process needs no set-up of its own.

A task (plain JSON-able data, so it pickles the same for every engine)::

    {"scene": "/abs/path/base.toml", "fixed": {"render.spp": 4},
     "out_dir": "/shared/batch", "frames": [{"index": 0, "name": "f0", "params": {...}}]}
"""

from __future__ import annotations

import functools
import os
import socket
import threading
import time
import traceback
from collections import OrderedDict
from pathlib import Path

from lenssim import scene as scene_mod
from lenssim.base.errors import OutputError, UserError
from lenssim.batch.manifest import file_entry
from lenssim.frame.pipeline import render_frame, write_outputs
from lenssim.frame.writer import FrameWriter
from lenssim.rendering import engine
from lenssim.rendering.renderer import Renderer

#: Set by the batch command's SIGINT/SIGTERM handler. An exception seen while it is set is
#: the interrupt surfacing through Mitsuba (wrapped in a RuntimeError), not a failed frame.
STOP = threading.Event()

_BASES: OrderedDict = OrderedDict()
_RENDERERS: OrderedDict = OrderedDict()
MAX_CACHED = 4


def init_process(threads: int | None = None) -> None:
    """Pool/worker initialiser: thread count for Dr.Jit and a compatible libLLVM."""
    if threads:
        os.environ["DRJIT_NUM_THREADS"] = str(int(threads))

    engine.configure_llvm()


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _cache_get(cache: OrderedDict, key, make):
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = make()
    cache[key] = value
    while len(cache) > MAX_CACHED:
        cache.popitem(last=False)
    return value


def base_scene(scene_path: str, fixed: dict):
    """The base scene with the sweep's [set] applied (cached per process)."""
    import json

    key = (scene_path, json.dumps(fixed, sort_keys=True, default=str))
    return _cache_get(_BASES, key, lambda: scene_mod.load(scene_path, values=fixed))


def frame_scene(base, frame: dict):
    """The validated scene of one frame (raises ConfigError when its parameters are invalid)."""
    import copy

    raw = copy.deepcopy(base.raw)
    scene_mod.apply_values(raw, frame["params"])
    return scene_mod.from_dict(raw, source=base.source, base_dir=base.base_dir, name=frame["name"])


def renderer_for(scene):

    return _cache_get(_RENDERERS, Renderer.geometry_key(scene), lambda: Renderer(scene))


def batch_entry(frame: dict) -> dict:
    """The frame's ``batch`` truth entry: its index, name and parameters. With it the truth
    leaves the wall time out (the manifest keeps it), so the same seed gives the same bytes."""
    return {"index": frame["index"], "name": frame["name"], "params": frame["params"]}


def _failed(record: dict, exc: BaseException, kind: str) -> None:

    if STOP.is_set():
        raise KeyboardInterrupt from exc
    if isinstance(exc, UserError):
        record["error"], record["error_kind"] = str(exc), "invalid parameters"
    else:
        record["error"], record["error_kind"] = f"{type(exc).__name__}: {exc}", kind
        record["traceback"] = "".join(traceback.format_exception(exc, limit=6))


def _render(task: dict, frame: dict):
    """Render one frame; returns (record, (result, render settings) or None). Never raises for a
    bad frame."""
    t0 = time.perf_counter()
    record = {
        "index": frame["index"],
        "name": frame["name"],
        "params": frame["params"],
        "status": "error",
        "files": [],
        "error": None,
        "worker": worker_id(),
    }
    result = None
    try:
        base = base_scene(task["scene"], task.get("fixed", {}))
        scene = frame_scene(base, frame)
        renderer = renderer_for(scene)
        load_s = time.perf_counter() - t0  # the frame's scene read, and loaded into Mitsuba when new
        result = render_frame(scene, renderer, batch=batch_entry(frame)), scene.render
        # the how-many-th frame of this process's loaded scene: 1 = it was loaded for this one
        record["loaded_scene_frame"] = renderer.frames_rendered
        record["render_time_s"] = result[0].wall_time_s
        # where the time went (lenssim.base.timings); write is added once the files are written
        record["timings_s"] = result[0].timings_s
        record["timings_s"]["load"] += load_s
        if result[0].engine_log:  # what Mitsuba and Dr.Jit logged (the truth leaves it out in a batch)
            record["engine_log"] = result[0].engine_log
    except Exception as exc:  # a failed frame is recorded; the batch goes on
        _failed(record, exc, "render failed")
        result = None
    record["wall_time_s"] = time.perf_counter() - t0
    return record, result


def _write(task: dict, record: dict, result) -> dict:
    """Write a rendered frame's files (one set, renamed into place together) and complete its
    record. A write the system refuses (:class:`~lenssim.base.errors.OutputError`: a full disk, a
    read-only file system) is raised, not recorded: it is the folder's problem, not the frame's,
    and it stops the batch."""

    if result is None:
        return record
    t0 = time.perf_counter()
    out_dir = Path(task["out_dir"])
    rendered, settings = result
    try:
        paths = write_outputs(rendered, out_dir, record["name"], settings)
        record["files"] = [file_entry(Path(p), out_dir) for p in paths]
        record["status"] = "ok"
    except OutputError:
        raise
    except Exception as exc:
        _failed(record, exc, "writing failed")
    record["write_time_s"] = time.perf_counter() - t0
    record["wall_time_s"] += record["write_time_s"]
    return record


def render_one(task: dict, frame: dict) -> dict:
    """Render and write one frame; returns its manifest record (never raises for a bad frame)."""
    record, result = _render(task, frame)
    return _write(task, record, result)


#: Set to "0" to write every frame on the rendering thread (the reference of the writer-thread tests).
WRITE_THREAD_ENV = "LENSSIM_WRITE_THREAD"


def render_chunk(task: dict, on_record=None, overlap: bool | None = None) -> list[dict]:
    """Render every frame of ``task`` in order; ``on_record(record)`` after each one, on this
    thread, once the frame's files are whole (a batch appends its manifest line there).

    With ``overlap`` the files of frame i are written (PNG/EXR compression, hashing) on a
    second thread while frame i+1 renders (:class:`lenssim.frame.writer.FrameWriter`, depth 1: at
    most one frame waits to be written); the files and records are the same either way.
    ``overlap=None``: on unless the environment sets ``LENSSIM_WRITE_THREAD=0``.
    """

    init_process()
    out: list[dict] = []

    def emit(rec):
        if on_record is not None:
            on_record(rec)
        out.append(rec)

    frames = task["frames"]
    if overlap is None:
        overlap = os.environ.get(WRITE_THREAD_ENV, "1") != "0"
    with FrameWriter(threaded=overlap and len(frames) > 1) as writer:
        for frame in frames:
            if STOP.is_set():
                raise KeyboardInterrupt
            record, result = _render(task, frame)
            writer.submit(functools.partial(_write, task, record, result), emit)
    return out
