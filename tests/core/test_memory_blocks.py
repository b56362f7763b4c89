"""Work done in blocks to bound memory gives the same values as one whole-array pass."""

import numpy as np

from lenssim.base import srgb


def test_srgb_8bit_blocks_give_the_same_codes(monkeypatch):
    rng = np.random.default_rng(3)
    img = rng.normal(0.4, 0.5, (37, 29, 3)).astype(np.float32)
    img[0, 0, 0], img[1, 1, 1], img[2, 2, 2] = np.nan, np.inf, -np.inf
    whole = srgb.srgb_8bit(img, 1.7)  # one block (the input is smaller than _SRGB_BLOCK)
    monkeypatch.setattr(srgb, "_SRGB_BLOCK", 1000)  # 4 blocks, the last one partial
    for x, e in ((img, 1.7), (img.astype(np.float64), 1.7), (img[:, ::2], 1.0)):
        got = srgb.srgb_8bit(x, e)
        assert got.dtype == np.uint8 and got.shape == x.shape
        ref = whole if x is img or x.dtype == np.float64 else srgb.srgb_8bit(np.ascontiguousarray(x), e)
        assert np.array_equal(got, ref)
    assert whole[0, 0, 0] == 0 and whole[1, 1, 1] == 255 and whole[2, 2, 2] == 0
    assert len(np.unique(whole)) > 100


def test_depth_map_blocks_give_the_same_bytes(monkeypatch):
    import lenssim
    from lenssim.rendering import renderer

    scene = lenssim.load(
        "scenes/checkerboard.toml",
        overrides=[
            "camera.resolution=[40, 30]",
            "camera.fx_px=51.25",
            "camera.fy_px=50.78",
            "camera.principal_point_px=[20.1, 14.8]",
            "render.spp=1",
        ],
    )
    r = renderer.Renderer(scene)
    whole = r.depth_map(scene.camera)
    monkeypatch.setattr(renderer, "DEPTH_BLOCK_RAYS", 77)  # 16 blocks, the last one partial
    blocks = r.depth_map(scene.camera)
    assert blocks.dtype == np.float32 and blocks.shape == (30, 40)
    assert whole.tobytes() == blocks.tobytes()
    assert np.isfinite(whole).any() and np.ptp(whole[np.isfinite(whole)]) > 0
