"""render.sampler: every Mitsuba sampler the calibration study compares is a scene choice; the
truth records it and the count Mitsuba took (it rounds some counts up)."""

import pytest

import lenssim
from lenssim.errors import ConfigError

SCENE = """
[render]
spp = 4
[camera]
model = "pinhole"
resolution = [16, 12]
fx_px = 20.0
fy_px = 20.0
position = [0.0, 0.0, -0.75]
look_at = [0.0, 0.0, 0.0]
[[lights]]
type = "constant"
radiance = 1.0
"""


@pytest.mark.parametrize("sampler, spp, taken", [("orthogonal", 4, 4), ("orthogonal", 16, 25),
                                                 ("ldsampler", 9, 16), ("multijitter", 6, 6)])
def test_sampler_is_used_and_recorded(tmp_path, sampler, spp, taken):
    path = tmp_path / "s.toml"
    path.write_text(SCENE)
    scene = lenssim.load(path, overrides=[f"render.sampler={sampler}", f"render.spp={spp}"])
    render = lenssim.render(scene).truth["render"]
    assert (render["sampler"], render["spp"], render["samples_per_pixel_taken"]) == (sampler, spp, taken)


def test_unknown_sampler_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENE)
    with pytest.raises(ConfigError, match="render.sampler"):
        lenssim.load(path, overrides=["render.sampler=sobol"])
