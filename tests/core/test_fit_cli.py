"""``lenssim fit``: the command around :func:`lenssim.fit` — its files (a one-frame sweep file that
``lenssim batch`` renders, fit.json, convergence.csv, the previews) and its one-line refusals."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import lenssim
from lenssim.base.exr import write_exr
from lenssim.cli import main
from lenssim.frame.grad import scene_at

BOARD = Path(__file__).resolve().parents[2] / "scenes" / "checkerboard.toml"
SMALL = ["camera.resolution=[160, 120]", "camera.fx_px=205", "camera.fy_px=203", "render.spp=16"]


@pytest.fixture(scope="module")
def target(tmp_path_factory):
    truth = [
        *SMALL,
        'lens.distortion.model="opencv"',
        "lens.distortion.k1=-0.12",
        "camera.principal_point_px=[80.6, 59.2]",
    ]
    image = lenssim.render(lenssim.load(BOARD, [*truth, "render.seed=9"]), stages=["lens_warp"]).image
    path = tmp_path_factory.mktemp("fit") / "target.exr"
    write_exr(path, {"RGB": image})
    return path


def _args(target, out, params="camera.fx_px,camera.principal_point_px,lens.distortion.k1"):
    sets = [a for key in SMALL for a in ("--set", key)]
    inits = [
        'lens.distortion.model="opencv"',
        "lens.distortion.k1=-0.08",
        "camera.fx_px=214",
        "camera.principal_point_px=[85.6, 59.2]",
    ]
    return [
        "fit",
        str(BOARD),
        "--target",
        str(target),
        "--params",
        params,
        *sets,
        *[a for i in inits for a in ("--init", i)],
        "-o",
        str(out),
        "--quiet",
    ]


def test_fit_writes_a_sweep_file_of_the_fitted_scene(tmp_path, target):
    out = tmp_path / "out"
    assert main(_args(target, out)) == 0
    assert {p.name for p in out.iterdir()} == {
        "fitted.toml",
        "fit.json",
        "convergence.csv",
        "convergence.png",
        "before.png",
        "after.png",
        "residual.png",
    }
    summary = json.loads((out / "fit.json").read_text())
    assert summary["fitted"]["camera.fx_px"] == pytest.approx(205.0, rel=2e-3)
    assert abs(summary["fitted"]["camera.principal_point_px.0"] - 80.6) <= 0.05
    assert summary["fitted"]["lens.distortion.k1"] == pytest.approx(-0.12, rel=0.03)
    sweep = tomllib.loads((out / "fitted.toml").read_text())
    assert not Path(sweep["scene"]).is_absolute()  # relative to the sweep file
    assert sweep["set"]["camera.principal_point_px"][1] == pytest.approx(59.2, abs=0.05)
    assert main(["batch", str(out / "fitted.toml"), "-o", str(tmp_path / "b"), "--progress", "none", "--quiet"]) == 0
    assert (tmp_path / "b" / "fitted.exr").is_file()
    assert len((out / "convergence.csv").read_text().splitlines()) > 5


@pytest.mark.parametrize(
    "change, words",
    [
        ({"params": "camera.focal_length_mm"}, "--params"),
        ({"target": "target.png"}, "must be a linear EXR"),
        ({"target": "missing.exr"}, "file not found"),
    ],
    ids=["not-differentiable", "png-target", "missing-target"],
)
def test_bad_fits_are_one_line_and_write_nothing(tmp_path, target, capsys, change, words):
    png = tmp_path / "target.png"
    png.write_bytes(b"not really")
    chosen = {"target": target, "params": "camera.fx_px"} | {
        k: (tmp_path / v if k == "target" else v) for k, v in change.items()
    }
    out = tmp_path / "out"
    assert main(_args(chosen["target"], out, chosen["params"])) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_fitted_pose_is_written_as_the_scenes_own_kind_of_pose(tmp_path):
    """``--params camera.pose`` from a start 5 mm off: fitted.toml gives the camera's position,
    look_at and up (the scene's kind of pose), the camera of fit.json's move from the start, and
    nearer the truth than the start (measured 1.4 mm at this small, noisy 160×120 × 16 spp frame,
    where a sideways move and a turn look alike; tests/core/test_fit.py has the recovery)."""
    small = [*SMALL, "camera.principal_point_px=[80.6, 59.2]"]
    truth = lenssim.load(BOARD, small)
    image = lenssim.render(truth.with_overrides(["render.seed=9"]), stages=["lens_warp"]).image
    path = tmp_path / "target.exr"
    write_exr(path, {"RGB": image})
    out = tmp_path / "out"
    sets = [a for key in small for a in ("--set", key)]
    start = ["--init", "camera.position=[0.055, 0.12, -0.75]"]
    assert (
        main(
            [
                "fit",
                str(BOARD),
                "--target",
                str(path),
                "--params",
                "camera.pose",
                *sets,
                *start,
                "-o",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    sweep = tomllib.loads((out / "fitted.toml").read_text())
    assert {"camera.position", "camera.look_at", "camera.up"} <= set(sweep["set"])
    fitted = lenssim.load(BOARD, [f"{k}={json.dumps(v)}" for k, v in sweep["set"].items()])
    moved = scene_at(lenssim.load(BOARD, [*small, start[1]]), json.loads((out / "fit.json").read_text())["fitted"])
    assert np.allclose(fitted.camera.rotation, moved.camera.rotation, atol=1e-12)
    assert np.allclose(fitted.camera.centre, moved.camera.centre, atol=1e-12)
    assert np.linalg.norm(fitted.camera.centre - truth.camera.centre) <= 2.5e-3


@pytest.mark.parametrize("loss", ["l1", "ssim"])
def test_loss_iters_and_no_plot_flags(tmp_path, target, capsys, loss):
    out = tmp_path / "out"
    assert main([*_args(target, out), "--loss", loss, "--iters", "3", "--no-plot"]) == 0
    assert (out / "fitted.toml").is_file() and not (out / "convergence.png").exists()
    fitted = json.loads((out / "fit.json").read_text())["fitted"]
    assert abs(fitted["camera.fx_px"] - 205.0) < abs(214.0 - 205.0)  # three steps per level: towards the truth
    assert main([*_args(target, tmp_path / "bad"), "--iters", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--iters" in err and len(err.splitlines()) == 1 and not (tmp_path / "bad").exists()
