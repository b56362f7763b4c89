"""Engine selection: the Mitsuba variant to run, after a compatible libLLVM
(:mod:`lenssim.base.llvm`).

:func:`set_variant` prefers a CUDA variant when a GPU works, the LLVM variant
next, and falls back to ``scalar_*`` with a one-line warning that says how to get the
fast path.

This module imports neither drjit nor mitsuba at import time.
"""

from __future__ import annotations

import dataclasses
import sys

from lenssim.base import mitsuba_plugins
from lenssim.base.llvm import FAST_PATH_HINT, LLVM_ORIGINS, LLVMChoice, configure_llvm
from lenssim.rendering import engine_log


@dataclasses.dataclass
class EngineReport:
    variant: str | None
    reason: str
    llvm: LLVMChoice
    cuda: bool
    cuda_reason: str
    llvm_backend: bool
    available_variants: list[str]

    def lines(self) -> list[str]:
        out = []
        if self.llvm.path:
            where = LLVM_ORIGINS.get(self.llvm.origin, "origin unknown")
            out.append(f"libLLVM: {self.llvm.path} (version {self.llvm.version}, {where}): {self.llvm.reason}")
        else:
            out.append(f"libLLVM: none compatible ({self.llvm.reason})")
        for path, why in self.llvm.rejected:
            out.append(f"  rejected {path}: {why}")
        out.append(f"LLVM backend: {'usable' if self.llvm_backend else 'not usable'}")
        out.append(f"CUDA: {'usable' if self.cuda else 'not usable'} ({self.cuda_reason})")
        out.append(f"variant: {self.variant or 'none'}: {self.reason}")
        return out


def import_native() -> None:
    """Import Dr.Jit and Mitsuba (their native extensions) after :func:`configure_llvm`, with
    SIGINT and SIGTERM held until both are in: a KeyboardInterrupt raised inside an extension's
    initialisation makes it fail (an ImportError) or crash the process. A signal that came in
    the meantime is then raised as KeyboardInterrupt. Commands that install their own handlers
    call this first."""
    import signal
    import threading

    configure_llvm()
    held: list[int] = []
    old = {}
    if threading.current_thread() is threading.main_thread():  # handlers can only be set there
        old = {
            sig: signal.signal(sig, lambda signum, _frame: held.append(signum))
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
    try:
        import drjit  # noqa: F401
        import mitsuba  # noqa: F401
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if held:
        raise KeyboardInterrupt


def _cuda_usable() -> tuple[bool, str]:
    import drjit as dr

    try:
        ok = dr.has_backend(dr.JitBackend.CUDA)
    except Exception as exc:  # pragma: no cover - depends on the machine
        return False, f"CUDA backend failed to initialise: {exc}"
    if not ok:
        return False, "no NVIDIA GPU / CUDA driver found"
    return True, "NVIDIA GPU and CUDA driver found"


def probe(requested: str = "auto", spectral: bool = False) -> EngineReport:
    """Work out which Mitsuba variant will run, and why. Imports drjit/mitsuba."""
    llvm = configure_llvm()
    import drjit as dr
    import mitsuba as mi

    engine_log.install()  # before a backend starts: its warnings go to lenssim's log, not the terminal
    available = list(mi.variants())
    cuda, cuda_reason = _cuda_usable()
    llvm_ok = bool(llvm.path) and bool(dr.has_backend(dr.JitBackend.LLVM))  # has_backend gives 0 or 1
    colour = "spectral" if spectral else "rgb"

    if requested and requested != "auto":
        if requested not in available:
            return EngineReport(
                None,
                f"variant {requested!r} is not compiled into this Mitsuba (available: {', '.join(available)})",
                llvm,
                cuda,
                cuda_reason,
                llvm_ok,
                available,
            )
        if requested.startswith("cuda") and not cuda:
            return EngineReport(
                None, f"variant {requested!r} needs CUDA: {cuda_reason}", llvm, cuda, cuda_reason, llvm_ok, available
            )
        if requested.startswith("llvm") and not llvm_ok:
            return EngineReport(
                None,
                f"variant {requested!r} needs the LLVM backend: {llvm.reason}",
                llvm,
                cuda,
                cuda_reason,
                llvm_ok,
                available,
            )
        return EngineReport(requested, "requested", llvm, cuda, cuda_reason, llvm_ok, available)

    for name, ok, why in (
        (f"cuda_ad_{colour}", cuda, "GPU found: CUDA variant"),
        (f"llvm_ad_{colour}", llvm_ok, f"no usable GPU; LLVM {llvm.version} JIT on the CPU"),
    ):
        if ok and name in available:
            return EngineReport(name, why, llvm, cuda, cuda_reason, llvm_ok, available)
    name = f"scalar_{colour}"
    if name in available:
        return EngineReport(
            name,
            f"slow fallback (no GPU, no compatible LLVM): {FAST_PATH_HINT}",
            llvm,
            cuda,
            cuda_reason,
            llvm_ok,
            available,
        )
    return EngineReport(None, "no usable Mitsuba variant", llvm, cuda, cuda_reason, llvm_ok, available)


class EngineError(RuntimeError):
    """No Mitsuba variant can run as requested."""


_WARNED = False


def set_variant(requested: str = "auto", spectral: bool = False) -> str:
    """Select and activate a Mitsuba variant; returns its name.

    Warns once (one line on stderr) when falling back to a scalar variant. Loads Mitsuba's
    plugins from its own package folder (:func:`lenssim.base.mitsuba_plugins.preload`).
    """
    global _WARNED
    report = probe(requested, spectral)
    if report.variant is None:
        raise EngineError(report.reason)
    import mitsuba as mi

    if mi.variant() != report.variant:
        mi.set_variant(report.variant)

    engine_log.install()  # Mitsuba's logger exists once a variant is set

    mitsuba_plugins.preload()  # every plugin from the package folder, none from the cwd or a scene's folder
    if report.variant.startswith("scalar") and requested in ("auto", None) and not _WARNED:
        print(f"lenssim: warning: running the slow {report.variant} variant; {FAST_PATH_HINT}", file=sys.stderr)
        _WARNED = True
    return report.variant
