"""Row blocks: the sensor's per-pixel work split into horizontal bands run on a small thread pool.

numpy releases the GIL inside its loops over large arrays, so two bands of one image run on two
cores at once. Every function here gives the same bytes whatever the number of threads: a band's
result depends only on its own rows, and the random streams are keyed by the band's index
(:data:`lenssim.sensor.noise.BLOCK_ROWS` rows each), never by the thread that runs it.

Bands of :data:`WORK_ROWS` rows (an even number, so every band starts on the same Bayer row phase)
keep each band's arrays small enough to stay in the cache between the passes of one stage.
"""

from __future__ import annotations

import concurrent.futures
import importlib
import os
import threading

from lenssim.base.srgb import srgb_lut

#: Rows per band for work that draws no random numbers (even: bands keep the CFA row phase).
WORK_ROWS = 64
#: Images smaller than this (pixels) run on the calling thread: the pool costs more than it saves.
PARALLEL_MIN_PIXELS = 1 << 18
_POOL: concurrent.futures.ThreadPoolExecutor | None = None


def workers() -> int:
    """Threads the pool uses: the CPU count, at most 8."""
    return min(os.cpu_count() or 1, 8)


def band_rows(values_per_row: int, target: int = 1 << 16) -> int:
    """Rows per band (even, 2 to :data:`WORK_ROWS`) for bands of about ``target`` values: small enough
    that a stage's several passes over one band find it in the core's cache."""
    return max(2, min(WORK_ROWS, (target // max(1, values_per_row)) & ~1))


def for_row_blocks(
    n_rows: int, fill, n_pixels: int, block_rows: int = WORK_ROWS, min_pixels: int = PARALLEL_MIN_PIXELS
) -> list:
    """Call ``fill(index, rows)`` for each band ``rows = slice(r0, r0 + block_rows)`` of ``n_rows`` rows,
    on the pool when the image has at least ``min_pixels`` pixels; returns the results in band order."""
    global _POOL
    jobs = [(b, slice(r0, min(r0 + block_rows, n_rows))) for b, r0 in enumerate(range(0, n_rows, block_rows))]
    if n_pixels < min_pixels or workers() == 1 or len(jobs) == 1:
        return [fill(b, rows) for b, rows in jobs]
    if _POOL is None:
        _POOL = concurrent.futures.ThreadPoolExecutor(workers(), thread_name_prefix="lenssim-sensor")
    return list(_POOL.map(lambda job: fill(*job), jobs))


_PREFETCH: threading.Thread | None = None


def prefetch() -> threading.Thread:
    """Import what a process's first sensor frame needs (the sensor pipeline, OpenCV for the demosaic,
    the sRGB table: 0.1–0.3 s here) on a daemon thread, once per process, so that it overlaps the
    render instead of adding to the sensor stage. The frame itself waits for any import in progress
    (Python's import lock), so nothing depends on when the thread finishes."""
    global _PREFETCH
    if _PREFETCH is None:

        def load():
            try:
                for name in ("cv2", "lenssim.sensor.pipeline"):
                    importlib.import_module(name)

                srgb_lut()
            except Exception:  # noqa: BLE001 — the frame imports again and reports any error itself
                pass

        _PREFETCH = threading.Thread(target=load, name="lenssim-sensor-prefetch", daemon=True)
        _PREFETCH.start()
    return _PREFETCH
