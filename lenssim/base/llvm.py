"""A compatible libLLVM for Dr.Jit, chosen before drjit is imported.

Dr.Jit's LLVM backend aborts the whole process ("LLVM ERROR: Cannot select ... fminimum")
with libLLVM 15 (Debian 12's default) and older. It works with LLVM >= 17. So before
``drjit`` is imported anywhere, :func:`configure_llvm` looks for a compatible libLLVM and
points ``DRJIT_LIBLLVM_PATH`` at it; when none is found it points the variable at a path
that does not exist, so Dr.Jit disables its LLVM backend instead of loading an
incompatible library and crashing later. It looks only where a library is trusted to be:
``$DRJIT_LIBLLVM_PATH``, the system and LLVM install folders (:data:`LLVM_SEARCH_GLOBS`) and
wheels in the running interpreter's site-packages; never the current folder or other
``sys.path`` entries (a ``libLLVM*.so`` planted there would be loaded, its constructor run).

Here, not in :mod:`lenssim.rendering.engine`, because the sensor's Dr.Jit kernels run without a
Mitsuba variant too (``lenssim sensor ptc``). This module imports neither drjit nor mitsuba.
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import os
import re
import site
import sys
import sysconfig
from collections.abc import Mapping

MIN_LLVM_MAJOR = 17


_DISABLED_LLVM = "/nonexistent/lenssim-no-compatible-libLLVM.so"


#: System and LLVM install folders searched for libLLVM (after $DRJIT_LIBLLVM_PATH, before the
#: wheels in the interpreter's site-packages, :func:`_wheel_candidates`). Never the current
#: folder or other sys.path entries: a library found is loaded into the process.
LLVM_SEARCH_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/lib/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib",
    "/usr/local/opt/llvm/lib/libLLVM*.dylib",
)


FAST_PATH_HINT = (
    "install LLVM >= 17 (Debian/Ubuntu: `apt-get install libllvm19`) or set DRJIT_LIBLLVM_PATH to a libLLVM >= 17"
)


#: Where a chosen libLLVM came from (LLVMChoice.origin) → the words doctor prints.
LLVM_ORIGINS: dict[str | None, str] = {
    "env": "from $DRJIT_LIBLLVM_PATH",
    "system": "from a system library folder",
    "wheel": "from a Python wheel in this interpreter's site-packages",
}


@dataclasses.dataclass
class LLVMChoice:
    path: str | None
    version: str | None
    reason: str
    rejected: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    origin: str | None = None  #: a key of LLVM_ORIGINS (None when nothing was chosen)


def _version_from_name(path: str) -> tuple[int, ...] | None:
    name = os.path.basename(path)
    m = re.search(r"libLLVM[-.]?(\d+)(?:\.(\d+))?(?:\.(\d+))?", name)
    if m:
        return tuple(int(g) for g in m.groups() if g is not None)
    m = re.search(r"libLLVM\.so\.(\d+)(?:\.(\d+))?", name)
    if m:
        return tuple(int(g) for g in m.groups() if g is not None)
    # /usr/lib/llvm-19/lib/libLLVM.so
    m = re.search(r"llvm-(\d+)", path)
    if m:
        return (int(m.group(1)),)
    return None


def _version_by_loading(path: str) -> tuple[int, ...] | None:
    """Ask the library itself (LLVM >= 16 exports ``LLVMGetVersion``)."""
    try:
        lib = ctypes.CDLL(path)
        fn = lib.LLVMGetVersion
    except (OSError, AttributeError):
        return None
    major, minor, patch = ctypes.c_uint(), ctypes.c_uint(), ctypes.c_uint()
    fn.argtypes = [ctypes.POINTER(ctypes.c_uint)] * 3
    fn(ctypes.byref(major), ctypes.byref(minor), ctypes.byref(patch))
    return (major.value, minor.value, patch.value)


def site_package_folders() -> list[str]:
    """The running interpreter's own site-packages folders (absolute, existing): the system
    and virtual-environment ones, the user's when user site-packages are enabled. Not
    ``sys.path``, which holds the current folder (``python -m``, ``''``) and PYTHONPATH entries."""
    folders = list(site.getsitepackages())
    if site.ENABLE_USER_SITE:
        folders.append(site.getusersitepackages())
    paths = sysconfig.get_paths()
    folders += [paths["purelib"], paths["platlib"]]
    out = []
    for folder in folders:
        if folder and os.path.isabs(folder) and os.path.isdir(folder):
            real = os.path.realpath(folder)
            if real not in out:
                out.append(real)
    return out


def _wheel_candidates() -> list[str]:
    """libLLVM shipped inside installed Python packages (LLVM wheels): one folder level below
    the interpreter's site-packages (:func:`site_package_folders`), or in its lib/ or _lib/."""
    found = []
    for entry in site_package_folders():
        for pattern in ("*/lib/libLLVM*.so*", "*/libLLVM*.so*", "*/_lib/libLLVM*.so*"):
            found.extend(sorted(glob.glob(os.path.join(entry, pattern))))
    return found


def find_llvm(env: Mapping[str, str] | None = None) -> LLVMChoice:
    """Find a libLLVM >= :data:`MIN_LLVM_MAJOR`, newest first.

    ``$DRJIT_LIBLLVM_PATH`` is honoured when it names a compatible library; when it names
    an incompatible one it is rejected (with the reason) and the search goes on.
    """
    env = os.environ if env is None else env
    rejected: list[tuple[str, str]] = []
    user = env.get("DRJIT_LIBLLVM_PATH")
    if user and user != _DISABLED_LLVM:
        if not os.path.exists(user):
            rejected.append((user, "DRJIT_LIBLLVM_PATH does not exist"))
        else:
            ver = _version_from_name(user) or _version_by_loading(user)
            if ver is None or ver[0] >= MIN_LLVM_MAJOR:
                return LLVMChoice(
                    user,
                    ".".join(map(str, ver)) if ver else "unknown",
                    "from DRJIT_LIBLLVM_PATH",
                    rejected,
                    origin="env",
                )
            rejected.append((user, f"version {ver[0]} < {MIN_LLVM_MAJOR} crashes Dr.Jit"))
    candidates: list[tuple[tuple[int, ...], str, str]] = []
    seen = set()
    paths = [(p, "system") for g in LLVM_SEARCH_GLOBS for p in sorted(glob.glob(g))]
    paths += [(p, "wheel") for p in _wheel_candidates()]
    for path, origin in paths:
        real = os.path.realpath(path)
        if real in seen or not os.path.isfile(real):
            continue
        seen.add(real)
        ver = _version_from_name(path) or _version_from_name(real)
        if ver is None:
            continue
        if ver[0] < MIN_LLVM_MAJOR:
            rejected.append((path, f"version {ver[0]} < {MIN_LLVM_MAJOR} crashes Dr.Jit (fminimum)"))
            continue
        candidates.append((ver, path, origin))
    if not candidates:
        return LLVMChoice(None, None, f"no libLLVM >= {MIN_LLVM_MAJOR} found; {FAST_PATH_HINT}", rejected)
    ver, path, origin = max(candidates)
    return LLVMChoice(path, ".".join(map(str, ver)), "newest compatible library found", rejected, origin=origin)


_CONFIGURED: LLVMChoice | None = None


def configure_llvm() -> LLVMChoice:
    """Set ``DRJIT_LIBLLVM_PATH`` before drjit is imported. Idempotent."""
    global _CONFIGURED
    if _CONFIGURED is not None:
        return _CONFIGURED
    choice = find_llvm()
    if "drjit" in sys.modules and choice.path != os.environ.get("DRJIT_LIBLLVM_PATH"):
        # Too late to change what Dr.Jit loaded; report what we found anyway.
        choice.reason += " (drjit was imported before lenssim configured it)"
    else:
        os.environ["DRJIT_LIBLLVM_PATH"] = choice.path or _DISABLED_LLVM
    _CONFIGURED = choice
    return choice
