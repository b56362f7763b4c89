"""Write frames on one background thread while the next frame renders.

:class:`FrameWriter` runs a write job (a frame's EXR/PNG/raw/JSON set, its hashing) on one
thread while the caller renders the next frame: zlib (PNG), OpenEXR and hashlib release the
GIL, so the encoding costs the render almost nothing. Rules:

- **bounded**: at most ``depth`` jobs (default 1) wait or run at once; :meth:`submit` blocks
  until there is room, so at most ``depth + 1`` frames are held in memory (the one rendering
  and the ones waiting);
- **in order**: jobs run one after another in submission order, and each job's ``done``
  callback runs on the *caller's* thread (at a later :meth:`submit`, :meth:`drain` or
  :meth:`close`), only after its job returned: a batch appends a frame's manifest line there,
  so a line is never written before every file of its frame is whole;
- **errors surface at the caller**: an exception raised by a job is re-raised on the caller's
  thread at the next :meth:`submit`, :meth:`drain` or :meth:`close`, after the ``done`` of the
  jobs that finished before it (the jobs after it are dropped), so it reaches the command's
  usual one-line error and exit status;
- **interrupts leave whole files**: on Ctrl-C or another exception in the caller, leaving the
  ``with`` block waits for the job in flight (its files are one
  :func:`lenssim.base.atomic.file_set`, written under temporary names and renamed into place
  only when all are complete) and drops the ones not started; the finished job's ``done``
  still runs when the block ends normally, never after an exception (the frame is then
  rendered again on ``--resume``, to the same bytes).

``threaded=False`` runs every job at once on the caller's thread (same results, same order):
the reference the tests compare the threaded writer with.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable

#: Jobs that may wait or run at once by default (the frame rendering now is not counted).
DEFAULT_DEPTH = 1


class FrameWriter:
    """A bounded, ordered write queue on one thread (see the module notes)."""

    def __init__(self, depth: int = DEFAULT_DEPTH, threaded: bool = True, name: str = "lenssim-write"):
        if depth < 1:
            raise ValueError(f"depth must be >= 1 (got {depth})")
        self.depth = int(depth)
        self.threaded = bool(threaded)
        self._name = name
        self._cond = threading.Condition()
        self._queue: collections.deque = collections.deque()  # (job, done) not started
        self._finished: collections.deque = collections.deque()  # (done, value) waiting for the caller
        self._running = 0  # jobs started and not finished (0 or 1)
        self._error: BaseException | None = None
        self._closed = False
        self._thread: threading.Thread | None = None

    # -- the caller's side ----------------------------------------------------------------
    def submit(self, job: Callable[[], object], done: Callable[[object], None] | None = None) -> None:
        """Queue ``job()``; ``done(job's return value)`` runs later on this thread, after the job.
        Blocks while ``depth`` jobs are waiting or running. Re-raises an earlier job's error."""
        if self._closed:
            raise RuntimeError("FrameWriter is closed")
        self._run_done()
        self._raise_error()
        if not self.threaded:
            value = job()
            if done is not None:
                done(value)
            return
        with self._cond:
            while self._error is None and len(self._queue) + self._running >= self.depth:
                self._cond.wait()
            if self._error is None:
                self._queue.append((job, done))
                self._cond.notify_all()
        self._run_done()
        self._raise_error()
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name=self._name, daemon=False)
            self._thread.start()

    def drain(self) -> None:
        """Wait until every submitted job has finished, run their ``done`` callbacks, and
        re-raise a job's error."""
        if self.threaded:
            with self._cond:
                while self._error is None and (self._queue or self._running):
                    self._cond.wait()
        self._run_done()
        self._raise_error()

    def close(self) -> None:
        """:meth:`drain`, then stop the thread."""
        try:
            self.drain()
        finally:
            self._stop(cancel=False)

    def abort(self) -> None:
        """Drop the jobs not started, wait for the one in flight (its file set completes or is
        removed) and stop the thread; no ``done`` runs. For an exception in the caller."""
        self._stop(cancel=True)

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # -- internals ------------------------------------------------------------------------
    def _stop(self, cancel: bool) -> None:
        with self._cond:
            if cancel:
                self._queue.clear()
                self._finished.clear()
            self._closed = True
            self._cond.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None and thread.ident is not None:  # None: a signal came before start()
            thread.join()

    def _raise_error(self) -> None:
        err = self._error
        if err is not None:
            self._error = None
            with self._cond:
                self._queue.clear()
                self._finished.clear()
            raise err

    def _run_done(self) -> None:
        while True:
            with self._cond:
                if not self._finished:
                    return
                done, value = self._finished.popleft()
            if done is not None:
                done(value)

    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closed:
                    self._cond.wait()
                if not self._queue:
                    return
                job, done = self._queue.popleft()
                self._running = 1
            try:
                value = job()
            except BaseException as exc:  # re-raised on the caller's thread
                with self._cond:
                    self._error = exc
                    self._running = 0
                    self._queue.clear()
                    self._cond.notify_all()
                continue
            with self._cond:
                self._finished.append((done, value))
                self._running = 0
                self._cond.notify_all()
