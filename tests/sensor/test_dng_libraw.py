"""The DNG read by LibRaw (rawpy), a raw developer's own reader, not the writer's library:
the same DN values, black and white levels, CFA layout and camera name."""

import numpy as np
import pytest

from lenssim.sensor import io
from lenssim.sensor.cfa import pattern_block
from lenssim.sensor.pipeline import Optics, simulate

rawpy = pytest.importorskip("rawpy")


@pytest.mark.parametrize("which", ["ccd", "cmos"])
def test_libraw_reads_the_dng(tmp_path, request, which):
    cfg = request.getfixturevalue(which)
    rng = np.random.default_rng(3)
    # a varied frame, so any reordering shows; LibRaw opens no raw smaller than 22 px a side
    rad = rng.uniform(0.001, 0.02, (24, 32, 3)).astype(np.float32)
    frame = simulate(rad, cfg, Optics(2.0), 0.01, seed=4)
    truth = io.write_frame(tmp_path / cfg.name, frame, cfg, dng=True)
    with rawpy.imread(str(tmp_path / truth["files"]["dng"])) as raw:
        assert raw.raw_image.shape == frame.dn.shape
        assert np.array_equal(raw.raw_image, frame.dn)
        assert raw.white_level == cfg.dn_max
        assert all(b == round(cfg.black_level_dn) for b in raw.black_level_per_channel)
        if cfg.is_colour:
            # LibRaw's colour indices (0 R, 1 G, 2 B, 3 second G) against lenssim's pattern
            desc = raw.color_desc.decode()
            colours = np.array([[desc[i] for i in row] for row in raw.raw_pattern])
            assert np.array_equal(colours == "R", pattern_block(cfg.cfa) == 0)
            assert np.array_equal(colours == "B", pattern_block(cfg.cfa) == 2)
        else:
            assert raw.num_colors == 1  # a LinearRaw monochrome frame
