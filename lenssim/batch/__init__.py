"""Batch renders: sweep files, resumable manifests, progress, local and Dask executors.

``lenssim batch sweeps/<name>.toml`` is :func:`lenssim.batch.engine.run_batch`; the sweep-file
syntax is in :mod:`lenssim.batch.sweep`, the manifest in :mod:`lenssim.batch.manifest`.
Importing this package imports neither drjit nor mitsuba.
"""

from lenssim.batch.engine import dry_run, plan, run_batch  # noqa: F401
from lenssim.batch.sweep import load as load_sweep  # noqa: F401
