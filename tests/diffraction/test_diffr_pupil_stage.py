"""``[lens.diffraction] model = "pupil"`` in the frame pipeline: refused without a lens system (one
line, exit 2), the tiled stage keeps the flux, its truth per channel and tile, the cache, and a
tiny render through it."""

from __future__ import annotations

import copy
import json
import types
from pathlib import Path

import numpy as np
import pytest

from lenssim.diffraction import pupil_stage
from lenssim.diffraction.frame_stage import Diffraction
from lenssim.scene.loader import from_dict

pytest.importorskip("scipy")
tomli_w = pytest.importorskip("tomli_w")
LENS = str(Path(__file__).resolve().parents[2] / "lenses" / "asphere-pcx-50.toml")


def lens_scene(W=48, H=32, **diffraction):
    return {
        "render": {"spp": 1, "seed": 1},
        "camera": {
            "model": "lens",
            "lens_file": LENS,
            "resolution": [W, H],
            "pixel_pitch_um": 5.0,
            "f_number": 8.0,
            "focus_distance_m": 5.0,
            "position": [0.0, 0.0, 0.0],
            "look_at": [0.0, 0.0, 1.0],
        },
        "objects": [{"type": "sphere", "position": [0.0, 0.0, 5.0], "radius": 0.05}],
        "lights": [{"type": "constant", "radiance": 1.0}],
        "lens": {"diffraction": {"model": "pupil", "wavelengths_nm": [610.0, 550.0, 465.0], **diffraction}},
    }


def run_cli(tmp_path, raw, capsys, *extra):
    from lenssim.cli import main

    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(raw))
    out = tmp_path / "out"
    code = main(["render", str(path), "-o", str(out), *extra])
    return code, capsys.readouterr().err.strip(), out


@pytest.mark.parametrize(
    "change, needle",
    [
        (
            {"camera": {"model": "thinlens", "focal_length_mm": 50.0, "lens_file": None}},
            "'pupil' needs a traced lens system",
        ),
        ({"diffraction": {"tiles": [0, 3]}}, "lens.diffraction.tiles[0]: must be >= 1"),
        (
            {"camera": {"resolution": [32, 12]}, "diffraction": {"tiles": [4, 16]}},
            "more tiles than the frame has pixels",
        ),
        ({"diffraction": {"pupil_grid": 8}}, "lens.diffraction.pupil_grid: must be >= 16"),
        ({"diffraction": {"tile": [4, 3]}}, "did you mean 'tiles'"),
        ({"camera": {"f_number": 16.0}}, "needs more memory than the frame"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, change, needle):
    raw = lens_scene(W=32, H=24)
    for k, v in change.get("camera", {}).items():
        if v is None:
            raw["camera"].pop(k)
        else:
            raw["camera"][k] = v
    raw["lens"]["diffraction"].update(change.get("diffraction", {}))
    code, err, out = run_cli(tmp_path, raw, capsys)
    print(err)
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert needle in err and "lens.diffraction" in err
    assert not out.exists() or not any(out.iterdir())


def _stage(raw, plan=False):
    """The stage and its context; ``plan``: with the margin the stage asks for (its request's
    margin_px), else the frame alone."""
    from lenssim.base.stage import RenderRequest

    scene = from_dict(copy.deepcopy(raw), source="<pupil>")
    stage = Diffraction.from_scene(scene)
    ctx = types.SimpleNamespace(
        scene=scene, camera=scene.camera, request=RenderRequest(camera=scene.camera, spp=1, seed=1)
    )
    if plan:
        stage.plan(ctx.request, ctx)
    return scene, stage, ctx


def _padded(img, margin_px):
    mx, my = margin_px
    return np.pad(img, ((my, my), (mx, mx), (0, 0)))


def test_stage_renders_its_kernels_radius_as_margin_and_reports_each_tile():
    """The margin is the largest kernel radius: a uniform scene stays uniform to the frame's last
    pixel (no light is missing from beyond the edges; the kernels' variation across the tiles
    alone moves it), an interior patch keeps its flux, and the truth reports the margin."""
    raw = lens_scene(W=64, H=48, tiles=[3, 2])
    scene, stage, ctx = _stage(raw, plan=True)
    assert isinstance(stage, pupil_stage.PupilStage)
    margin = ctx.request.margin_px
    assert margin[0] > 0 and ctx.request.camera.width == 64 + 2 * margin[0]
    rng = np.random.default_rng(2)
    uniform = np.ones((48 + 2 * margin[1], 64 + 2 * margin[0], 3), np.float32)
    flat = stage.apply(uniform, ctx)
    assert flat.shape == (48, 64, 3)
    print("uniform scene: max |out - 1|", np.abs(flat - 1.0).max())
    assert np.abs(flat - 1.0).max() < 1e-3
    img = np.zeros((48, 64, 3), np.float32)
    img[20:28, 28:36] = rng.random((8, 8, 3)) + 20.0 * (np.arange(8)[:, None, None] == 0)
    out = stage.apply(_padded(img, margin), ctx)
    rel = np.abs(out.sum(axis=(0, 1), dtype=np.float64) / img.sum(axis=(0, 1), dtype=np.float64) - 1.0)
    assert rel.max() < 1e-3  # the kernels reach 20 λN ≈ 7 px, less than the patch's 20 px to the edges
    assert np.abs(out - img).max() > 1e-3  # it did blur
    truth = json.loads(json.dumps(stage.truth(ctx)))["diffraction"]
    assert truth["margin"]["px"] == list(margin) and not truth["margin"]["capped"]
    assert truth["margin"]["energy_left_out"] == [0.0, 0.0]
    assert truth["model"] == "pupil" and truth["tiles"] == [3, 2]
    assert [c["channel"] for c in truth["channels"]] == ["R", "G", "B"]
    for c in truth["channels"]:
        assert len(c["tiles"]) == 2 and all(len(row) == 3 for row in c["tiles"])
        for row in c["tiles"]:
            for f in row:
                assert 0.0 < f["strehl_ratio"] <= 1.0 + 1e-12 and f["rms_wavefront_waves"] >= 0.0
                assert f["fwhm_m"] > 0 and f["kernel_fwhm_m"] > 0 and f["wave_psf_sampled"]
    # the d-line design is nearly stigmatic near the axis: G (550 nm) is close to diffraction-limited,
    # B (465 nm) sees the singlet's axial colour (focus set at G)
    g = truth["channels"][1]["tiles"][0][1]
    b = truth["channels"][2]["tiles"][0][1]
    assert g["strehl_ratio"] > 0.8 and b["strehl_ratio"] < g["strehl_ratio"]
    # a second stage of the same camera reuses the PSFs (one computation per batch)
    psfs = stage.applied[0]
    _, again, ctx2 = _stage(raw, plan=True)
    again.apply(_padded(img, margin), ctx2)
    assert again.applied[0] is psfs
    assert list(psfs.plans) == [(48, 64, 3, margin)]  # and the kernels' spectra (tiles.plan), made once
    raw["camera"]["f_number"] = 5.6  # another camera's stage: only its PSFs keep their spectra
    _, other, ctx3 = _stage(raw)
    other.apply(img, ctx3)
    assert other.applied[0] is not psfs and list(other.applied[0].plans) == [(48, 64, 3, (0, 0))]
    assert not psfs.plans


def test_tiny_render_through_the_pupil_stage(tmp_path, capsys):
    raw = lens_scene(W=64, H=48, tiles=[2, 2])
    code, err, out = run_cli(tmp_path, raw, capsys)
    assert code == 0, err
    truth = json.loads(next(out.glob("*.json")).read_text())
    d = truth["diffraction"]
    assert d["model"] == "pupil" and d["applied_to"] == "output image"
    assert len(d["channels"][1]["tiles"]) == 2


def test_default_wavelengths_are_the_traced_ones_without_a_sensor():
    raw = lens_scene(W=64, H=48, tiles=[1, 1])
    raw["camera"]["wavelengths_nm"] = [600.0, 540.0, 470.0]
    del raw["lens"]["diffraction"]["wavelengths_nm"]
    _, stage, _ = _stage(raw)
    assert stage.wavelengths_nm == (600.0, 540.0, 470.0)


def test_a_diffraction_limited_lens_gives_the_airy_model():
    """The stigmatic singlet on the axis, one tile: the pupil model's image of a point is the
    "airy" model's at the working f-number (lenssim.diffraction.stage: the OTF alone on the frame,
    no second pixel box) to 5e-3 of the peak (measured 7e-4, 1.5e-3, 3.1e-3 for R, G, B: the 64²
    pupil grid's OTF and the kernel's periodic tail beyond 20 λN vs the Airy tail beyond it)."""
    W = H = 160
    raw = lens_scene(W=W, H=H, tiles=[1, 1])
    raw["camera"].update(f_number=11.0, pixel_pitch_um=2.0)
    img = np.zeros((H, W, 3), np.float32)
    img[H // 2, W // 2] = 1.0
    _, stage, ctx = _stage(raw)
    raw["lens"]["diffraction"]["model"] = "airy"
    del raw["lens"]["diffraction"]["tiles"]
    _, airy, ctx_airy = _stage(raw)
    ours, ref = stage.apply(img, ctx), airy.apply(img, ctx_airy)
    for c in range(3):
        err = np.abs(ours[..., c] - ref[..., c]).max() / ref[..., c].max()
        assert err < 5e-3, (c, err)
        assert abs(float(ours[..., c].sum()) - 1.0) < 1e-5
