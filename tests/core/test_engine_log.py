"""The engine's own log lines (Mitsuba's, Dr.Jit's) never reach the terminal: they go to lenssim's
log, shown with -v, and into the run record (issue 22 §3)."""

import json
import subprocess
import sys
from pathlib import Path

from test_sampler_choice import SCENE as SAMPLER_SCENE

from lenssim.rendering import engine_log

SCENE = SAMPLER_SCENE.replace("spp = 4", 'spp = 3\nsampler = "ldsampler"')
CALIB_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "calib_checkerboard.toml"
ROUNDING = "Sample count should be square and power of two"


def lenssim_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "lenssim", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_calib_make_prints_no_engine_line(tmp_path):
    """The issue's command: before, one red Mitsuba WARN per view (ldsampler rounding 1 to 4)."""
    proc = lenssim_cli(
        "calib",
        "make",
        CALIB_SCENE,
        "--views",
        2,
        "--spp",
        4,
        "--no-exr",
        "--set",
        "camera.resolution=[320,240]",
        "-o",
        tmp_path / "ds",
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout + proc.stderr
    assert "WARN" not in out and "[LowDiscrepancySampler]" not in out and "drjit" not in out.lower(), out
    view = json.loads(next((tmp_path / "ds" / "images").glob("*.json")).read_text())["render"]
    assert (view["spp"], view["samples_per_pixel_taken"]) == (4, 4)


def test_engine_lines_are_shown_with_v_and_kept_in_the_truth(tmp_path):
    (tmp_path / "s.toml").write_text(SCENE)
    quiet = lenssim_cli("render", tmp_path / "s.toml", "-o", tmp_path / "q")
    assert quiet.returncode == 0, quiet.stderr
    assert "mitsuba:" not in quiet.stderr and "WARN [" not in quiet.stderr
    # lenssim's own warning names the key and both counts
    assert "render.sampler: 'ldsampler' takes 4 samples per rendered pixel for the 3 asked" in quiet.stderr
    verbose = lenssim_cli("render", tmp_path / "s.toml", "-o", tmp_path / "v", "-v")
    assert verbose.returncode == 0, verbose.stderr
    assert f"lenssim: mitsuba: WARN [LowDiscrepancySampler] {ROUNDING}" in verbose.stderr
    truth = json.loads((tmp_path / "v" / "s.json").read_text())["render"]
    assert any(ROUNDING in line for line in truth["engine_log"])
    assert truth["samples_per_pixel_taken"] == 4 and truth["spp"] == 3


def test_drjit_lines_are_routed(capfd):
    """A Dr.Jit warning (its Python module's callback writes it to stderr) goes to lenssim's log
    instead: one sent through Dr.Jit's own jit_log."""
    import ctypes
    import os

    import drjit as dr

    from lenssim.rendering import engine

    engine.set_variant("auto")
    engine_log.take()
    core = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
    jit_log = core._Z7jit_log8LogLevelPKcz
    jit_log.argtypes, jit_log.restype = [ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p], None
    jit_log(dr.LogLevel.Warn.value, b"lenssim test: %s", b"a routed warning")
    assert "drjit: lenssim test: a routed warning" in engine_log.take()
    assert "a routed warning" not in capfd.readouterr().err
