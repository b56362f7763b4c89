"""``lenssim dolly``: the subject keeps its projected height (within 0.5 %) while the
background magnification follows the prediction [d/(d + Δ)] / [d₀/(d₀ + Δ)] (within 0.5 %),
both measured from marker centroids in the rendered frames; the GIF has every frame."""

import csv
from pathlib import Path

import numpy as np
import pytest

from lenssim.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "scenes" / "dolly.toml")


@pytest.fixture(scope="module")
def dolly(tmp_path_factory):
    out = tmp_path_factory.mktemp("dolly")
    assert main(["dolly", SCENE, "--frames", "5", "-o", str(out), "--progress", "none", "--quiet"]) == 0
    with open(out / "dolly.csv") as fh:
        return out, list(csv.DictReader(fh))


def test_subject_height_constant_background_as_predicted(dolly):
    out, rows = dolly
    assert len(rows) == 5
    h = np.array([float(r["subject_measured_px"]) for r in rows])
    assert np.abs(h / h.mean() - 1).max() < 0.005
    d = np.array([float(r["distance_m"]) for r in rows])
    delta = 7.9  # background markers (z = 7.9) behind the subject markers (z = 0)
    predicted = (d / (d + delta)) / (d[0] / (d[0] + delta))
    measured = np.array([float(r["background_measured_ratio"]) for r in rows])
    np.testing.assert_allclose(measured, predicted, rtol=0.005)
    assert measured[-1] > 1.7  # the background grows by ×1.77 from 3 m to 7.5 m
    f = np.array([float(r["focal_length_mm"]) for r in rows])
    m = 0.025 / (3.0 - 0.025)
    np.testing.assert_allclose(f, 1e3 * m * d / (1 + m), rtol=1e-9)  # f tied to d
    print(
        f"\nsubject height spread {100 * np.abs(h / h.mean() - 1).max():.3f} %, background ratio error "
        f"{100 * np.abs(measured / predicted - 1).max():.3f} %"
    )


def test_animation(dolly):
    out, rows = dolly
    from PIL import Image

    gif = Image.open(out / "dolly.gif")
    assert gif.n_frames == 5 and gif.size == (480, 270)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--frames", "1"], "--frames"),
        (["--end-distance-m", "-2"], "--end-distance-m"),
        (["--subject", "nobody"], "nobody"),
    ],
)
def test_bad_input(argv, needle, tmp_path, capsys):
    assert main(["dolly", SCENE, "-o", str(tmp_path / "o")] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err


def test_mp4_has_every_frame(dolly, tmp_path):
    """``--format mp4`` (imageio-ffmpeg, H.264): every rendered frame, in order, at the frame size."""
    pytest.importorskip("imageio_ffmpeg")
    import imageio.v3 as iio

    from lenssim.base.animation import write_animation

    out, rows = dolly
    pngs = sorted(out.glob("dolly_*.png"))
    assert len(pngs) == 5
    video = iio.imread(write_animation(pngs, tmp_path / "dolly.mp4", 12.0), plugin="FFMPEG")
    frames = np.stack([iio.imread(p) for p in pngs]).astype(np.float64)
    assert video.shape == frames.shape == (5, 270, 480, 3)
    err = np.abs(video.astype(np.float64) - frames).mean(axis=(1, 2, 3))  # lossy: a few codes per pixel
    assert err.max() < 6.0, err
    order = [int(np.argmin([np.abs(v.astype(np.float64) - f).mean() for f in frames])) for v in video]
    assert order == list(range(5))
