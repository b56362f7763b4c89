"""render.sampler: every Mitsuba sampler the calibration study compares is a scene choice; the
truth records it and the count Mitsuba took (it rounds some counts up)."""

import pytest
from scene_toml import CONSTANT_1, pinhole, scene_toml

import lenssim
from lenssim.base.errors import ConfigError

SCENE = "\n" + scene_toml(
    {"spp": 4}, pinhole([16, 12], [0.0, 0.0, -0.75], [0.0, 0.0, 0.0], fx_px=20.0, fy_px=20.0), lights=[CONSTANT_1]
)


@pytest.mark.parametrize(
    "sampler, spp, taken", [("orthogonal", 4, 4), ("orthogonal", 16, 25), ("ldsampler", 9, 16), ("multijitter", 6, 6)]
)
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


# -- the samples taken are the samples asked (issue 22 §3) ---------------------------------------
def test_samples_taken_is_mitsubas_own_rounding():
    """lenssim.rendering.samplers.samples_taken against each Mitsuba sampler's own sample_count()."""
    import mitsuba as mi

    from lenssim.rendering import engine, samplers

    engine.set_variant("auto")
    for kind in samplers.KINDS:
        for n in range(1, 140):
            taken = mi.load_dict({"type": kind, "sample_count": n}).sample_count()
            assert samplers.samples_taken(kind, n) == taken, (kind, n)


@pytest.mark.parametrize("spp", [1, 2, 3, 4, 5, 6, 7, 8, 12, 16])
def test_lenssims_own_choices_take_the_samples_asked(spp):
    from lenssim.calib.dataset import DATASET_SAMPLERS
    from lenssim.rendering import samplers

    for kind in (samplers.resolve("auto", spp), samplers.first_exact(DATASET_SAMPLERS, spp)):
        assert samplers.samples_taken(kind, spp) == spp, (kind, spp)


def test_a_warped_frame_takes_the_samples_asked(tmp_path):
    """The warp renders its ideal frame at supersample² × fewer samples per ideal pixel (1 for
    --spp 4 at 2×): a sampler that rounds 1 up to 4 took 4× the work (the calib datasets' ldsampler)."""
    path = tmp_path / "s.toml"
    path.write_text(SCENE + '[lens.distortion]\nmodel = "opencv"\nk1 = -0.2\n')
    scene = lenssim.load(path, overrides=["render.spp=4"])
    render = lenssim.render(scene).truth["render"]
    assert (render["spp"], render["samples_per_pixel_taken"]) == (4, 4)
    assert lenssim.render(scene).truth["lens"]["ideal_render"]["spp_per_ideal_pixel"] == 1
