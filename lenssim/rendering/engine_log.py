"""The engine's log (Mitsuba's and Dr.Jit's messages) routed into lenssim's own.

Left alone, Mitsuba prints its warnings in red on the terminal (e.g. "WARN [LowDiscrepancySampler]
Sample count should be square and power of two, rounding to 4") and Dr.Jit writes its own to
``sys.stderr``. :func:`install` (called by :func:`lenssim.rendering.engine.set_variant`, once a variant is
active) takes both over:

- Mitsuba: the logger's appenders are replaced by one :class:`mitsuba.Appender` that hands each
  line (date and thread left out) to :func:`record`;
- Dr.Jit: its log callback (the one its Python module installs to write to ``sys.stderr``) is
  replaced, through ``jit_set_log_level_callback`` of ``libdrjit-core``, by one that does the
  same. Where that symbol cannot be found (another Dr.Jit), Dr.Jit's messages are switched off
  instead (``drjit.set_log_level``) and say so in lenssim's log.

Each line goes to the Python logger ``lenssim.rendering.engine`` at level INFO (so nothing reaches the
terminal unless asked: ``lenssim -v``, or a handler of the caller's) and is kept until
:func:`take` hands it to the run record: :func:`lenssim.frame.pipeline.render_frame` puts the lines
taken during a frame into its truth's ``render.engine_log`` (a batch frame's into its manifest
line instead, so the same seed keeps the same truth bytes).

Nothing here imports drjit or mitsuba at import time.
"""

from __future__ import annotations

import ctypes
import logging
import os
import threading

LOGGER = logging.getLogger("lenssim.rendering.engine")

#: The mangled name of ``void jit_set_log_level_callback(LogLevel, void (*)(LogLevel, const char*))``
#: in libdrjit-core (Dr.Jit 1.x, C++ linkage).
_DRJIT_SET_CALLBACK = "_Z26jit_set_log_level_callback8LogLevelPFvS_PKcE"
_DRJIT_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.c_char_p)

_lock = threading.Lock()
_pending: list[str] = []
_installed: set = set()  # "drjit", "mitsuba": what is routed already
_keep: list = []  # the ctypes callback and the Mitsuba appender, alive as long as the process


def record(source: str, text: str) -> None:
    """One engine line: logged to ``lenssim.rendering.engine`` (INFO) and kept for :func:`take`."""
    line = f"{source}: {' '.join(str(text).split())}"
    with _lock:
        _pending.append(line)
    LOGGER.info(line)


def take() -> list[str]:
    """The engine lines recorded since the last call (oldest first), removed from the store."""
    with _lock:
        out = list(_pending)
        _pending.clear()
    return out


def _install_mitsuba() -> None:
    import mitsuba as mi

    class _Appender(mi.Appender):
        def append(self, level, text):
            record("mitsuba", text)

        def log_progress(self, progress, name, formatted, eta, ptr=None):
            return None

    logger = mi.logger()  # type: ignore[operator]  # mitsuba's stub: variant functions typed object
    formatter = logger.formatter()
    for setter in ("set_has_date", "set_has_thread"):
        if hasattr(formatter, setter):
            getattr(formatter, setter)(False)
    appender = _Appender()
    logger.clear_appenders()
    logger.add_appender(appender)
    _keep.append(appender)


def _install_drjit() -> None:
    import drjit as dr

    level = dr.LogLevel.Warn.value
    try:
        core = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
        set_callback = getattr(core, _DRJIT_SET_CALLBACK)
    except (OSError, AttributeError):
        dr.set_log_level(dr.LogLevel.Disable)
        LOGGER.info("drjit: its log callback could not be reached; its messages are switched off")
        return
    set_callback.argtypes = [ctypes.c_int, _DRJIT_CALLBACK]
    set_callback.restype = None

    def _callback(level_value, message):
        record("drjit", message.decode("utf-8", "replace") if message else "")

    callback = _DRJIT_CALLBACK(_callback)
    _keep.append(callback)
    set_callback(level, callback)


def install() -> None:
    """Route Dr.Jit's log into lenssim's, and Mitsuba's once a variant is active (its logger is
    made with the variant); each once per process. :func:`lenssim.rendering.engine.probe` calls it before
    Dr.Jit first starts a backend (which may warn), :func:`lenssim.rendering.engine.set_variant` again."""
    if "drjit" not in _installed:
        _install_drjit()
        _installed.add("drjit")
    if "mitsuba" not in _installed:
        import mitsuba as mi

        if mi.variant() is not None:
            _install_mitsuba()
            _installed.add("mitsuba")
