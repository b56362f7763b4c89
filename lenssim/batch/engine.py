"""Run a sweep: plan the frames, group them by geometry, render on an executor, keep the manifest.

Executors (all run :func:`lenssim.batch.worker.render_chunk` on plain-data tasks):

- ``inline``: this process, frames one after another on one loaded scene per geometry
  (the default with one worker: Dr.Jit already uses every core for one frame).
- ``processes``: a local process pool (``--workers N``), each process with ``cores / N``
  Dr.Jit threads; each process keeps its loaded scenes between chunks.
- ``dask``: a ``dask.distributed`` cluster — the scheduler at ``--scheduler tcp://HOST:8786``,
  or a ``LocalCluster`` of N worker processes when no address is given. Outputs are written
  by the workers straight into the batch folder, which must be a path all workers share.

Only the coordinator (this process) writes ``manifest.jsonl``; a frame counts as done once
its line is fsynced. A kill at any moment leaves complete files (atomic renames), maybe a
torn last manifest line (ignored and cut on resume) and maybe a few stray temporary files
(removed on resume). A frame's files are one set renamed into place together, its JSON last
(:func:`lenssim.base.atomic.file_set`), and its manifest line lists them all with their SHA-256:
resume counts a frame as done only when that line is there and every file matches it.

The batch folder is created and probed before any frame renders (:mod:`lenssim.base.outdir`).
A write the system refuses (a full disk, a read-only file system), a frame's file or a
manifest line, stops the batch with :class:`~lenssim.base.errors.OutputError` (one line, exit
status 1): the frames recorded so far stay valid, and ``--resume`` finishes the batch.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from lenssim._version import __version__
from lenssim.base.atomic import FOREIGN_STALE_S, remove_stale_temps, write_text
from lenssim.base.errors import ConfigError, KeyPathError, OutputError, UnknownKeyError, UserError
from lenssim.base.jsonfile import dumps
from lenssim.base.names import file_stem_problem
from lenssim.base.outdir import prepared
from lenssim.batch import manifest as manifest_mod
from lenssim.batch import sweep as sweep_mod
from lenssim.batch import worker
from lenssim.batch.progress import make_progress as mk
from lenssim.rendering.renderer import Renderer
from lenssim.scene.loader import from_dict
from lenssim.scene.overrides import apply_values

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

ENGINES = ("auto", "inline", "processes", "dask")
MAX_TRIES = 3  # pool breaks a task may see before its frames are recorded as lost


@dataclasses.dataclass
class PlannedFrame:
    index: int
    name: str
    params: dict
    geometry: str | None = None  # None: invalid parameters
    error: str | None = None

    def task_frame(self) -> dict:
        return {"index": self.index, "name": self.name, "params": self.params}


@dataclasses.dataclass
class Plan:
    sweep: sweep_mod.Sweep
    frames: list[PlannedFrame]

    @property
    def groups(self) -> dict[str, list[PlannedFrame]]:
        out: dict[str, list[PlannedFrame]] = {}
        for f in self.frames:
            if f.geometry is not None:
                out.setdefault(f.geometry, []).append(f)
        return out


#: Errors of a key itself (it does not exist, or addresses no value), not of its value: a sweep
#: whose axes use such a key is wrong as a whole, not in one frame.
KEY_ERRORS = (UnknownKeyError, KeyPathError)


def _set_error(sweep: sweep_mod.Sweep, exc: ConfigError) -> ConfigError:
    """An error of the base scene with the sweep's fixed keys applied, named where the value
    came from: ``<sweep file>: set.<key>`` for the file's ``[set]``, ``--set: <key>`` for the
    command line's, the scene file's own key otherwise."""
    k = exc.key or ""
    from_set = exc.source in ("--set", str(sweep.scene_path))
    keys = (
        [key for key in sweep.fixed if key == k or key.startswith(k + ".") or k.startswith(key + ".")]
        if k and from_set
        else []
    )
    if not keys or keys[0] in sweep.set_from_cli:
        return exc
    return exc.relocated(sweep.source, f"set.{keys[0]}")


def plan(sweep: sweep_mod.Sweep) -> Plan:
    """Validate every frame (invalid ones are kept, with their error) and find its geometry.

    Errors of the sweep itself (the base scene, [set], a key that does not exist) raise
    :class:`ConfigError`; an invalid value of one frame does not.
    """

    try:
        base = worker.base_scene(str(sweep.scene_path), sweep.fixed)
    except ConfigError as exc:
        raise _set_error(sweep, exc) from None
    # A key that does not exist is an error of the sweep file, not of one frame.
    if sweep.frames:
        for key, value in sweep.frames[0].params.items():
            try:
                raw = apply_values(copy.deepcopy(base.raw), {key: value})
                if key.split(".")[0] in ("lens", "sensor"):  # free-form tables: checked on validation
                    from_dict(raw, source=base.source, base_dir=base.base_dir)
            except ConfigError as exc:
                k = exc.key or ""
                if (exc.source == "--set" and isinstance(exc, KEY_ERRORS)) or (
                    isinstance(exc, UnknownKeyError) and (key == k or key.startswith(k + "."))
                ):
                    raise exc.relocated(sweep.source, f"axes: {key}") from None
    frames = []
    for f in sweep.frames:
        params = dict(f.params)
        if sweep.seeds == "per-frame" and "render.seed" not in params:
            params["render.seed"] = (base.render.seed + f.index) % 2**31
        pf = PlannedFrame(f.index, f.name, params)
        try:
            scene = worker.frame_scene(base, pf.task_frame())
            pf.geometry = Renderer.geometry_key(scene)
        except UserError as exc:
            pf.error = str(exc)
        frames.append(pf)
    return Plan(sweep, frames)


def make_tasks(
    groups: dict[str, list[PlannedFrame]], scene: str, fixed: dict, out_dir: Path, chunk: int | None
) -> list[dict]:
    tasks = []
    for frames in groups.values():
        size = chunk or len(frames)
        for i in range(0, len(frames), size):
            tasks.append(
                {
                    "scene": scene,
                    "fixed": fixed,
                    "out_dir": str(out_dir),
                    "frames": [f.task_frame() for f in frames[i : i + size]],
                }
            )
    return tasks


def lost_records(task: dict, why: str) -> list[dict]:
    return [
        {
            "index": f["index"],
            "name": f["name"],
            "params": f["params"],
            "status": "error",
            "files": [],
            "error": why,
            "error_kind": "worker lost",
            "wall_time_s": 0.0,
        }
        for f in task["frames"]
    ]


# -- executors --------------------------------------------------------------------------------
class InlineExecutor:
    name = "inline"
    workers = 1

    def start(self) -> None:
        pass

    def close(self) -> None:
        pass

    def run(self, tasks, on_record) -> None:
        for task in tasks:
            worker.render_chunk(task, on_record)


class ProcessExecutor:
    name = "processes"

    def __init__(self, workers: int):
        self.workers = max(1, workers)
        self.threads = max(1, (os.cpu_count() or 1) // self.workers)

    def start(self) -> None:
        pass

    def close(self) -> None:
        pass

    def run(self, tasks, on_record) -> None:
        """A worker that dies (killed, out of memory, a crash in native code) breaks the pool:
        a fresh pool takes over the unfinished tasks; a task that was in flight when a pool
        broke :data:`MAX_TRIES` times is recorded as failed (``worker lost``)."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        tries = {id(t): 0 for t in tasks}
        left = list(tasks)
        while left:
            pool = ProcessPoolExecutor(
                self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=worker.init_process,
                initargs=(self.threads,),
            )
            retry = []
            try:
                futures = {pool.submit(worker.render_chunk, t): t for t in left}
                for fut in as_completed(futures):
                    task = futures[fut]
                    try:
                        records = fut.result()
                    except OutputError:  # the disk, not the frame: stop the batch
                        raise
                    except BrokenProcessPool as exc:
                        tries[id(task)] += 1
                        if tries[id(task)] < MAX_TRIES:
                            retry.append(task)
                            continue
                        records = lost_records(task, f"worker lost {MAX_TRIES} times: {exc}")
                    except Exception as exc:
                        records = lost_records(task, f"{type(exc).__name__}: {exc}")
                    for rec in records:
                        on_record(rec)
            except BaseException:
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
            left = sorted(retry, key=lambda t: t["frames"][0]["index"])


class DaskExecutor:
    name = "dask"
    client: Client | None  # set by start()
    cluster: LocalCluster | None

    def __init__(self, scheduler: str | None, workers: int):
        self.scheduler = scheduler
        self.workers = max(1, workers)

    def start(self) -> None:
        """Connect (or start the local cluster) before any file is written."""
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UserError('the dask engine needs dask.distributed: pip install "dask[distributed]"') from None
        self.cluster = None
        if self.scheduler:
            timeout = os.environ.get("LENSSIM_DASK_CONNECT_TIMEOUT", "20s")
            try:
                self.client = Client(self.scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from None
        else:
            threads = max(1, (os.cpu_count() or 1) // self.workers)
            os.environ.setdefault("DRJIT_NUM_THREADS", str(threads))
            self.cluster = LocalCluster(
                n_workers=self.workers, threads_per_worker=1, processes=True, dashboard_address=":0"
            )
            self.client = Client(self.cluster)

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
            self.client = None
        cluster = getattr(self, "cluster", None)
        if cluster is not None:
            cluster.close()
            self.cluster = None

    def run(self, tasks, on_record) -> None:
        from distributed import as_completed

        client = self.client
        assert client is not None  # start() connected it
        futures = {}
        try:
            stamp = time.time_ns()
            for t in tasks:
                key = f"lenssim-frames-{t['frames'][0]['index']}-{len(t['frames'])}-{stamp}"
                futures[client.submit(worker.render_chunk, t, key=key, pure=False)] = t
            for fut in as_completed(list(futures)):
                try:
                    records = fut.result()
                except OutputError:  # the disk, not the frame: stop the batch
                    raise
                except Exception as exc:  # KilledWorker and friends
                    records = lost_records(futures[fut], f"worker lost: {type(exc).__name__}: {exc}")
                for rec in records:
                    on_record(rec)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def make_executor(engine: str, workers: int, scheduler: str | None):
    if engine not in ENGINES:
        raise UserError(f"--engine: must be one of {', '.join(ENGINES)} (got {engine!r})")
    if scheduler or engine == "dask":
        return DaskExecutor(scheduler, workers)
    if engine == "processes" or (engine == "auto" and workers > 1):
        return ProcessExecutor(workers)
    return InlineExecutor()


# -- the batch --------------------------------------------------------------------------------
@dataclasses.dataclass
class BatchResult:
    out_dir: Path
    total: int
    ok: int
    failed: int
    skipped: int
    rendered: int
    wall_s: float

    @property
    def exit_code(self) -> int:
        return 0 if self.failed == 0 and self.ok == self.total else 1


def _clean_tmp(out_dir: Path, foreign_age_s: float = FOREIGN_STALE_S) -> None:
    """Remove the temporary files of writers that are gone (:func:`lenssim.base.atomic.remove_stale_temps`)."""
    remove_stale_temps(out_dir, foreign_age_s)


def _batch_info(sweep, n_frames) -> dict:

    return {
        "sweep": str(Path(sweep.source).resolve()),
        "sweep_sha256": sweep.sha256,
        "scene": str(sweep.scene_path),
        "set": sweep.fixed,
        "frames": n_frames,
        "lenssim_version": __version__,
    }


def run_batch(
    sweep_path,
    out_dir=None,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    engine: str = "auto",
    progress: str = "auto",
    log_interval: float = 10.0,
    chunk: int | None = None,
    stream=None,
) -> BatchResult:
    """Render a sweep into ``out_dir`` (default ``renders/<sweep name>``).

    ``sweep_path`` is a sweep file or a :class:`~lenssim.batch.sweep.Sweep` (e.g. built by
    ``sweep.from_dict`` in a tool that makes its own frames, like a calibration set).
    """
    stream = stream or sys.stderr
    t0 = time.perf_counter()
    if isinstance(sweep_path, sweep_mod.Sweep):
        sweep = sweep_path
        if not sweep.sha256:
            import hashlib
            import json

            sweep.sha256 = hashlib.sha256(
                json.dumps(
                    [sweep.fixed, [dataclasses.asdict(f) for f in sweep.frames]], sort_keys=True, default=str
                ).encode()
            ).hexdigest()
    else:
        sweep = sweep_mod.load(sweep_path)
    if not out_dir:  # the default folder is named by the sweep file: a plain stem only
        problem = file_stem_problem(Path(sweep.source).stem)
        if problem:
            raise UserError(
                f"{sweep.source}: the file's stem names the default output folder and {problem}; pass -o DIR"
            )
        out_dir = Path("renders") / Path(sweep.source).stem
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"{out_dir}: exists and is not a folder")
    out_dir = out_dir.resolve()
    man_path = out_dir / manifest_mod.MANIFEST
    info_path = out_dir / manifest_mod.BATCH_INFO
    for path in (man_path, info_path):  # no link, fifo or folder in their place
        manifest_mod.check_index_file(path)
    if man_path.exists() and not resume:
        raise UserError(
            f"{out_dir}: already holds a batch ({manifest_mod.MANIFEST}); pass --resume to "
            "finish it, or choose another -o"
        )
    if resume and info_path.exists():
        old = manifest_mod.read_info(info_path)
        if old.get("sweep_sha256") and old["sweep_sha256"] != sweep.sha256:
            raise UserError(
                f"{sweep.source}: the sweep (its file or --set) changed since this batch began in "
                f"{out_dir} (SHA-256 differs); render it into a new folder"
            )
    the_plan = plan(sweep)
    executor = make_executor(engine, workers, scheduler)

    with prepared(out_dir):  # created and written once before any frame renders
        executor.start()
        try:
            return _run(sweep, the_plan, executor, out_dir, resume, progress, log_interval, chunk, stream, t0)
        finally:
            executor.close()


def _run(sweep, the_plan, executor, out_dir, resume, progress, log_interval, chunk, stream, t0):
    man_path = out_dir / manifest_mod.MANIFEST
    man = manifest_mod.Manifest(man_path)  # locked: no other batch writes here from now on
    try:
        return _render_todo(sweep, the_plan, executor, out_dir, resume, progress, log_interval, chunk, stream, t0, man)
    finally:
        man.close()


def _render_todo(sweep, the_plan, executor, out_dir, resume, progress, log_interval, chunk, stream, t0, man):
    man_path = out_dir / manifest_mod.MANIFEST
    info_path = out_dir / manifest_mod.BATCH_INFO
    _clean_tmp(out_dir)

    if not resume or not info_path.exists():
        write_text(info_path, dumps(_batch_info(sweep, len(the_plan.frames))) + "\n")

    previous = manifest_mod.read(man_path) if resume else {}
    ok_before = set()
    todo: dict[str, list[PlannedFrame]] = {}
    invalid = []
    for f in the_plan.frames:
        rec = previous.get(f.index)
        if f.geometry is None:
            invalid.append((f, rec))
            continue
        if (
            rec is not None
            and rec.get("name") == f.name
            and rec.get("params") == f.params
            and manifest_mod.verify(rec, out_dir) is None
        ):
            ok_before.add(f.index)
            continue
        todo.setdefault(f.geometry, []).append(f)
    n_todo = sum(len(v) for v in todo.values())
    n_workers = getattr(executor, "workers", 1)
    if chunk is None and not isinstance(executor, InlineExecutor):
        chunk = max(1, min(16, math.ceil(n_todo / (3 * n_workers)))) if n_todo else 1
    tasks = make_tasks(todo, str(sweep.scene_path), sweep.fixed, out_dir, chunk)

    total = len(the_plan.frames)
    counts = {"ok": len(ok_before), "failed": 0, "rendered": 0}
    for f, rec in invalid:
        if rec is None or rec.get("error") != f.error:
            man.append(
                {
                    "index": f.index,
                    "name": f.name,
                    "params": f.params,
                    "status": "error",
                    "files": [],
                    "error": f.error,
                    "error_kind": "invalid parameters",
                    "wall_time_s": 0.0,
                }
            )
        counts["failed"] += 1
    if resume:
        print(
            f"batch: resuming {out_dir}: {len(ok_before)} frames complete, {n_todo} to render"
            + (f", {len(invalid)} invalid" if invalid else ""),
            file=stream,
            flush=True,
        )
    bar = make_progress(total, len(ok_before) + len(invalid), progress, log_interval, stream)

    def on_record(rec: dict) -> None:
        man.append(rec)
        counts["rendered"] += 1
        good = rec.get("status") == "ok"
        counts["ok" if good else "failed"] += 1
        bar.advance(good)

    try:
        if tasks:
            executor.run(tasks, on_record)
    finally:
        bar.close()
    _clean_tmp(out_dir, 0.0)  # every task has ended: what is left is from a worker that died mid-write
    result = BatchResult(
        out_dir, total, counts["ok"], counts["failed"], len(ok_before), counts["rendered"], time.perf_counter() - t0
    )
    return result


def make_progress(total, done, mode, interval, stream):

    return mk(total, done, mode, interval, stream)


def dry_run(sweep_path, stream=None) -> int:
    """List the frames a sweep (a file or a :class:`~lenssim.batch.sweep.Sweep`) would render:
    index, name, parameters; validates them."""
    import json

    stream = stream or sys.stdout
    sweep = sweep_path if isinstance(sweep_path, sweep_mod.Sweep) else sweep_mod.load(sweep_path)
    the_plan = plan(sweep)
    for f in the_plan.frames:
        status = "" if f.error is None else f"  INVALID: {f.error}"
        print(f"{f.index:6d}  {f.name}  {json.dumps(f.params, separators=(',', ':'))}{status}", file=stream)
    n_bad = sum(f.error is not None for f in the_plan.frames)
    print(
        f"{len(the_plan.frames)} frames, {len(the_plan.groups)} geometry group(s)"
        + (f", {n_bad} invalid" if n_bad else "")
        + f"; base scene {sweep.scene_path}",
        file=stream,
    )
    return 0
