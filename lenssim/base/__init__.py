"""The ground every other package stands on: errors, names, input and image files, output files
written atomically, the schema machinery, timings, the one frame-stage protocol
(:mod:`lenssim.base.stage`), the libLLVM choice and small checks.

Nothing here imports the rest of lenssim (an import-linter contract in pyproject.toml), and
nothing here imports drjit or mitsuba at module level.
"""
