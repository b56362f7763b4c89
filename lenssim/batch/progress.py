"""Batch progress: a live bar on a terminal (rich), plain periodic lines otherwise.

The plain form (CI, cluster logs) prints one line every ``interval`` seconds and a last one
at the end, e.g. ``batch: 120/500 frames (2 failed), 3.1 frames/s, ETA 2m03s``.
"""

from __future__ import annotations

import sys
import time


def _eta(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


class PlainProgress:
    def __init__(self, total: int, done: int = 0, interval: float = 10.0, stream=None, label: str = "batch"):
        self.total, self.done, self.failed = total, done, 0
        self.start_done = done
        self.interval, self.stream, self.label = interval, stream or sys.stderr, label
        self.t0 = self._last = time.monotonic()

    def rate(self) -> float:
        dt = time.monotonic() - self.t0
        n = self.done - self.start_done
        return n / dt if dt > 0 and n > 0 else 0.0

    def line(self) -> str:
        rate = self.rate()
        left = self.total - self.done
        eta = _eta(left / rate) if rate > 0 else ("0s" if left == 0 else "?")
        failed = f" ({self.failed} failed)" if self.failed else ""
        return f"{self.label}: {self.done}/{self.total} frames{failed}, {rate:.2f} frames/s, ETA {eta}"

    def advance(self, ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        now = time.monotonic()
        if now - self._last >= self.interval:
            self._last = now
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        print(self.line(), file=self.stream, flush=True)


class RichProgress(PlainProgress):
    def __init__(self, total: int, done: int = 0, interval: float = 10.0, stream=None, label: str = "batch"):
        super().__init__(total, done, interval, stream, label)
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]} frames/s"),
            TextColumn("{task.fields[failed]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=Console(file=self.stream),
            transient=False,
        )
        self._bar.start()
        self._task = self._bar.add_task(label, total=total, completed=done, rate="-", failed="")

    def advance(self, ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        self._bar.update(
            self._task, advance=1, rate=f"{self.rate():.2f}", failed=f"{self.failed} failed" if self.failed else ""
        )

    def close(self) -> None:
        self._bar.stop()


def make_progress(total: int, done: int = 0, mode: str = "auto", interval: float = 10.0, stream=None):
    """``mode``: auto (bar on a TTY, lines otherwise), bar, plain, or none."""
    stream = stream or sys.stderr
    if mode == "none":
        return _Silent(total, done)
    if mode == "bar" or (mode == "auto" and getattr(stream, "isatty", lambda: False)()):
        try:
            return RichProgress(total, done, interval, stream)
        except ImportError:
            pass
    return PlainProgress(total, done, interval, stream)


class _Silent(PlainProgress):
    def __init__(self, total, done):
        super().__init__(total, done, float("inf"))

    def advance(self, ok: bool = True) -> None:
        self.done += 1
        self.failed += 0 if ok else 1

    def close(self) -> None:
        pass
