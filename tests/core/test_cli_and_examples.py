"""The command line (console script, python -m) and the example scenes."""

import subprocess
import sys

import numpy as np
import pytest
from scene_toml import CONSTANT, pinhole, scene_toml
from shipped_scenes import POINT_SCENES, SCENES, small_overrides

import lenssim
from lenssim.cli import main


def test_help_lists_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "render" in out and "doctor" in out


def test_python_dash_m_runs_and_reports_bad_input_without_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "lenssim", "render", str(tmp_path / "missing.toml")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "not found" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_example_scene_renders(path, tmp_path):
    scene = lenssim.load(path)
    w, h = scene.camera.width, scene.camera.height
    if path.stem in POINT_SCENES:  # a point on black at full size (a smaller frame would miss it), its stages on
        from lenssim.frame.pipeline import render_frame

        result = render_frame(scene)
        assert np.isfinite(result.image).all() and result.image.sum() > 0.1  # the point's flux
        assert np.count_nonzero(result.image.max(axis=2) > 1e-3 * result.image.max()) > 100  # diffracted
        return
    small = scene.with_overrides(small_overrides(scene))
    result = lenssim.render(small)
    assert result.image.shape == (h // 8, w // 8, 3)
    assert np.isfinite(result.image).all() and result.image.mean() > 0.01


def test_render_command_writes_into_renders_name_by_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene = tmp_path / "tiny.toml"
    scene.write_text(scene_toml({"spp": 1}, pinhole([8, 8], [0, 0, -3], fx_px=10.0), [{"type": "sphere"}], [CONSTANT]))
    assert main(["render", str(scene), "--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "renders" / "tiny").iterdir()) == ["tiny.exr", "tiny.json", "tiny.png"]
    assert not list((tmp_path / "renders" / "tiny").glob(".lenssim-tmp-*"))
