"""Where a frame's time goes: ``render.timings_s`` = {load, compile, render, lens, sensor, write}.

:class:`FrameClock` splits one frame's wall time into consecutive laps, each charged to one
stage key, so the keys other than ``write`` add up to the frame's ``wall_time_s`` (the truth's):

- ``load``: the Mitsuba scene loaded for the frame (a new :class:`~lenssim.rendering.renderer.Renderer`)
  and the in-place updates of its object and light values; 0 s up to the updates when the
  frame reuses a loaded scene. A batch's manifest adds the time to read the frame's scene.
- ``compile``: Dr.Jit's kernel compilation during the frame, from ``dr.kernel_history()``
  (``codegen_time + backend_time`` of each kernel, a kernel found in the cache costs only its
  codegen); taken out of the lap it happened in. When the caller has Dr.Jit's kernel history
  on already (a profiler, a test counting kernels), the frame leaves it alone: ``compile`` is
  then 0 and the compile time stays in the laps.
- ``render``: Mitsuba's render(s), the stages' planning, the depth map;
- ``lens``: the lens stages' image steps (the warp), ``sensor``: the sensor's; a stage class
  names its key in :attr:`lenssim.base.stage.Stage.timing_key` (a new key is added to the table);
- ``write``: writing the frame's image files (EXR, PNG, raw); the JSON written after them is
  not counted (it holds the figure). Not part of ``wall_time_s``.

Seconds, ≥ 0, from ``time.perf_counter``. A batch frame's truth has no timings (its bytes
depend only on the seed); its manifest line keeps them (``timings_s``).
"""

from __future__ import annotations

import time
from typing import Any

#: The keys every frame's table has, in the order ``lenssim render --profile`` prints them.
STAGE_KEYS = ("load", "compile", "render", "lens", "sensor", "write")


class FrameClock:
    """Consecutive laps of one frame, charged to stage keys (see the module notes)."""

    def __init__(self) -> None:
        self.seconds = {k: 0.0 for k in STAGE_KEYS}
        self._dr: Any = None  # the drjit module while this clock owns its kernel history
        self._owns_history = False
        dr: Any  # the drjit module, or None
        try:
            import drjit as dr
        except ImportError:  # pragma: no cover - drjit is a dependency
            dr = None
        if dr is not None and not dr.flag(dr.JitFlag.KernelHistory):
            self._dr = dr
            dr.set_flag(dr.JitFlag.KernelHistory, True)
            dr.kernel_history()  # entries of earlier work are not this frame's
            self._owns_history = True
        self._start = self._last = time.perf_counter()

    def lap(self, key: str) -> None:
        """Charge the time since the previous lap to ``key`` (its kernel compiles to ``compile``)."""
        now = time.perf_counter()
        spent = now - self._last
        self._last = now
        compiled = min(spent, self._compile_s())
        self.seconds["compile"] += compiled
        self.seconds[key] = self.seconds.get(key, 0.0) + spent - compiled

    def elapsed(self) -> float:
        """Seconds from the clock's start to its last lap (the frame's wall time)."""
        return self._last - self._start

    def stop(self) -> dict:
        """Give Dr.Jit's kernel history back (off) and return the table (key → seconds)."""
        if self._owns_history:
            self._dr.kernel_history()
            self._dr.set_flag(self._dr.JitFlag.KernelHistory, False)
            self._owns_history = False
        return dict(self.seconds)

    def _compile_s(self) -> float:
        if not self._owns_history:
            return 0.0
        ms = 0.0
        for k in self._dr.kernel_history():
            ms += float(k.get("codegen_time", 0.0) or 0.0) + float(k.get("backend_time", 0.0) or 0.0)
        return ms / 1e3


def profile_table(timings: dict, wall_s: float | None = None) -> str:
    """``lenssim render --profile``'s table: stage, seconds, % of the frame (the sum of every
    key, the write included). One header line, one line per key, a total line."""
    total = sum(timings.values()) if wall_s is None else wall_s
    # a stage's own key (e.g. "diffraction") is printed with the image steps, before the sensor
    extra = [k for k in timings if k not in STAGE_KEYS]
    at = STAGE_KEYS.index("sensor")
    keys = list(STAGE_KEYS[:at]) + extra + list(STAGE_KEYS[at:])
    lines = [f"{'stage':<12}{'seconds':>10}{'% of frame':>12}"]
    for k in keys:
        s = float(timings.get(k, 0.0))
        lines.append(f"{k:<12}{s:>10.4f}{(100.0 * s / total if total > 0 else 0.0):>11.1f}%")
    lines.append(f"{'total':<12}{total:>10.4f}{100.0 if total > 0 else 0.0:>11.1f}%")
    return "\n".join(lines)
