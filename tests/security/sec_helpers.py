"""Helpers of the security tests: a shared library whose constructor leaves a marker file."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

MARKER_SOURCE = r"""
#include <stdio.h>
__attribute__((constructor)) static void leave_marker(void) {
    FILE *f = fopen(MARKER_PATH, "w");
    if (f) { fputs("loaded\n", f); fclose(f); }
}
"""


def build_marker_library(folder: Path, file_name: str, marker: Path) -> Path:
    """Compile ``folder/file_name``: a shared library that writes ``marker`` when loaded (its
    constructor runs at dlopen). Skips the test when there is no C compiler."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler (cc) to build the test library")
    folder.mkdir(parents=True, exist_ok=True)
    src = folder / "marker_lib.c"
    src.write_text(MARKER_SOURCE)
    out = folder / file_name
    subprocess.run(
        [cc, "-shared", "-fPIC", f'-DMARKER_PATH="{marker}"', "-o", str(out), str(src)], check=True, capture_output=True
    )
    return out


def run_lenssim(args, cwd: Path, timeout: float = 300, unset=()) -> subprocess.CompletedProcess:
    """``python -m lenssim ARGS`` in a fresh process (nothing loaded yet) with ``cwd``, without
    PYTHONPATH (the installed lenssim is found through the interpreter's site-packages) and
    without the environment variables ``unset``."""
    drop = {"PYTHONPATH", *unset}
    env = {k: v for k, v in os.environ.items() if k not in drop}
    return subprocess.run(
        [sys.executable, "-m", "lenssim", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
