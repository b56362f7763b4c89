"""lenssim.base.png: the PNG writer, decoded by Pillow (and OpenCV when installed), pixel for pixel."""

import numpy as np
import pytest
from PIL import Image

# Pillow reads 16-bit RGB back as 8 bits: that case is checked with OpenCV below.
from lenssim.base import png, srgb


# Pillow reads 16-bit RGB back as 8 bits: that case is checked with OpenCV below.
@pytest.mark.parametrize(
    "dtype, shape",
    [
        (np.uint8, (17, 23)),
        (np.uint8, (17, 23, 1)),
        (np.uint8, (17, 23, 3)),
        (np.uint8, (1, 1, 3)),
        (np.uint16, (17, 23)),
        (np.uint16, (17, 23, 1)),
    ],
)
def test_pillow_decodes_the_same_pixels(tmp_path, dtype, shape):
    rng = np.random.default_rng(7)
    img = rng.integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)
    path = tmp_path / "a.png"
    png.write_png(path, img)
    with Image.open(path) as im:
        im.load()  # Pillow checks every chunk's CRC and the zlib stream here
        back = np.asarray(im)
    want = img[..., 0] if img.ndim == 3 and img.shape[2] == 1 else img
    assert back.dtype == want.dtype and np.array_equal(back, want)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_opencv_decodes_rgb(tmp_path, dtype):
    cv2 = pytest.importorskip("cv2")
    img = np.random.default_rng(8).integers(0, np.iinfo(dtype).max, (9, 31, 3), endpoint=True).astype(dtype)
    png.write_png(tmp_path / "b.png", img)
    back = cv2.imread(str(tmp_path / "b.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    assert back.dtype == img.dtype and np.array_equal(back, img)


def test_deterministic_and_about_pillows_size_on_a_render(tmp_path):
    from markers import make_scene

    import lenssim

    cam = {
        "model": "pinhole",
        "resolution": [96, 64],
        "fx_px": 80.0,
        "position": [0.4, 0.3, -2.5],
        "look_at": [0, 0, 0],
    }
    scene = make_scene(
        cam,
        [{"type": "sphere", "radius": 0.6, "material": {"type": "diffuse", "reflectance": [0.7, 0.4, 0.2]}}],
        spp=16,
        extra={
            "lights": [
                {"type": "point", "position": [1, 2, -2], "intensity": 5.0},
                {"type": "constant", "radiance": 0.2},
            ]
        },
    )
    img = srgb.preview_8bit(lenssim.render(scene).image)
    assert png.encode(img) == png.encode(img.copy())
    Image.fromarray(img).save(tmp_path / "pil.png", compress_level=1)
    assert len(png.encode(img)) <= 1.1 * (tmp_path / "pil.png").stat().st_size


@pytest.mark.parametrize(
    "bad", [np.zeros((4, 4, 2), np.uint8), np.zeros((4, 4), np.float32), np.zeros((0, 4), np.uint8)]
)
def test_rejects_what_it_cannot_write(bad):
    with pytest.raises(ValueError, match="PNG"):
        png.encode(bad)
