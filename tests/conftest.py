"""Test configuration: find a compatible libLLVM before anything imports drjit."""

import os

os.environ.setdefault("DRJIT_NUM_THREADS", str(os.cpu_count() or 2))

from lenssim.rendering import engine  # noqa: E402

engine.configure_llvm()
