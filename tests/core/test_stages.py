"""Frame stages: a stage registered from a test changes the frame without any edit of
render_frame — its image step, its truth entry, its render plan (per-channel passes), and where
it sits in the list (the ideal image before the warp, numpy unless it takes device tensors)."""

import numpy as np
import pytest

from lenssim import scene as scene_mod
from lenssim.base import stage as stages
from lenssim.frame import stage_registry
from lenssim.frame.pipeline import render_frame
from lenssim.rendering.renderer import Renderer

W, H = 32, 24
RAW = {
    "render": {"spp": 4, "seed": 11, "max_depth": 2},
    "camera": {
        "model": "pinhole",
        "resolution": [W, H],
        "fx_px": 30.0,
        "fy_px": 29.0,
        "principal_point_px": [15.7, 11.2],
        "position": [0.0, 0.0, -1.0],
        "look_at": [0.0, 0.0, 0.0],
    },
    "objects": [
        {
            "type": "rectangle",
            "scale": 0.6,
            "rotation_deg": [0, 180, 0],
            "material": {
                "type": "diffuse",
                "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": 0.8, "scale": [3.0, 3.0]},
            },
        }
    ],
    "lights": [{"type": "constant", "radiance": 1.0}],
}
LENS = {"distortion": {"model": "opencv", "k1": -0.2}, "vignetting": {"natural": True}}


def scene(lens=None, **render):
    raw = {**RAW, "render": {**RAW["render"], **render}}
    if lens is not None:
        raw["lens"] = lens
    return scene_mod.from_dict(raw, source="<stages>")


class Doubling(stages.Stage):
    """A known transform (× 2, exact in float32) with its own truth entry."""

    name = "test_doubling"

    @classmethod
    def from_scene(cls, scene):
        return cls()

    def apply(self, image, ctx):
        assert isinstance(image, np.ndarray) and image.shape == (H, W, 3)  # after the warp: the output image
        return image * np.float32(2.0)

    def truth(self, ctx):
        return {"test_doubling": {"factor": 2.0}, "render": {"doubled": True}}


def test_builtin_registry_order_and_checks():
    assert stage_registry.registered_names() == [
        "mechanical_stop",
        "lens_rays",
        "diffraction",
        "lens_warp",
        "axial_chromatic",
        "sensor",
    ]
    with pytest.raises(ValueError, match="registered already"):
        stage_registry.register(type("Dup", (stages.Stage,), {"name": "sensor"}))
    with pytest.raises(ValueError, match="no stage named 'nope'"):
        stage_registry.register(Doubling, before="nope")
    with pytest.raises(ValueError, match="Stage subclass with a name"):
        stage_registry.register(type("Nameless", (stages.Stage,), {}))
    assert "test_doubling" not in stage_registry.registered_names()


def test_a_stage_registered_from_a_test_changes_the_frame():
    s = scene(LENS)
    renderer = Renderer(s)
    base = render_frame(s, renderer)
    with stage_registry.registered(Doubling, before="sensor"):
        assert stage_registry.registered_names()[-2:] == ["test_doubling", "sensor"]
        doubled = render_frame(s, renderer)
    assert "test_doubling" not in stage_registry.registered_names()
    assert base.image.max() > 0.1
    np.testing.assert_array_equal(doubled.image, 2.0 * base.image)  # after the warp, bit for bit
    t = doubled.truth
    assert t["test_doubling"] == {"factor": 2.0}
    assert list(t)[-2:] == ["lens", "test_doubling"]  # stage entries after the lens entry
    assert list(t["render"])[-1] == "doubled" and t["render"]["spp"] == base.truth["render"]["spp"]
    assert "test_doubling" not in t["render"]["timings_s"]  # timed under its timing_key: "lens"
    for truth in (t, base.truth):
        truth["render"].pop("wall_time_s"), truth["render"].pop("timings_s")
    t.pop("test_doubling"), t["render"].pop("doubled")
    assert t["render"].pop("stages") == [*base.truth["render"].pop("stages"), "test_doubling"]  # the names run
    assert t == base.truth  # nothing else in the truth changed
    np.testing.assert_array_equal(render_frame(s, renderer).image, base.image)  # unregistered: gone


class ChannelSeeds(stages.Stage):
    """Plans only: one render per channel, each with its own seed (no image step)."""

    name = "test_channel_seeds"

    @classmethod
    def from_scene(cls, scene):
        return cls()

    def plan(self, request, ctx):
        self.seeds = [p.seed for p in request.split_channels(3)]

    def truth(self, ctx):
        return {"render": {"channel_seeds": self.seeds}}


def test_a_planning_stage_gets_one_pass_per_channel():
    s = scene()
    renderer = Renderer(s)
    with stage_registry.registered(ChannelSeeds):
        frame = render_frame(s, renderer)
    assert frame.truth["render"]["channel_seeds"] == [11, 12, 13]
    assert "lens" not in frame.truth
    for c in range(3):
        expected = renderer.render_radiance(s.camera, 4, 11 + c)[..., c]
        np.testing.assert_array_equal(frame.image[..., c], expected)
    # the negative control: one render for all channels differs (other sample streams)
    assert not np.array_equal(frame.image, render_frame(s, renderer).image)


class IdealProbe(stages.Stage):
    """Placed before the warp: sees the overscanned ideal image, as numpy."""

    name = "test_ideal_probe"
    seen = []

    @classmethod
    def from_scene(cls, scene):
        return cls()

    def apply(self, image, ctx):
        IdealProbe.seen.append((type(image), image.shape, (ctx.request.camera.height, ctx.request.camera.width)))
        return image


def test_a_stage_before_the_warp_sees_the_ideal_image_on_the_host():
    s = scene(LENS, spp=16)
    IdealProbe.seen.clear()
    with stage_registry.registered(IdealProbe, before="lens_warp"):
        frame = render_frame(s)
    ((kind, shape, ideal_hw),) = IdealProbe.seen
    ideal = frame.truth["lens"]["ideal_render"]
    assert kind is np.ndarray and shape == (ideal["image_size"][1], ideal["image_size"][0], 3)
    assert ideal_hw == shape[:2] and ideal["supersample"] == 2 and shape[1] > 2 * W
    assert frame.truth["render"]["spp"] == 16 and ideal["spp_per_ideal_pixel"] == 4
    assert frame.image.shape == (H, W, 3)


class Margin(stages.Stage):
    """Renders a margin around the frame and crops it again (what diffraction does, without its
    convolution): the frame must not change, whichever lens path renders it."""

    name = "test_margin"

    @classmethod
    def from_scene(cls, scene):
        return cls()

    def plan(self, request, ctx):
        request.set_margin((0.25, 0.25))

    def apply(self, image, ctx):
        mx, my = ctx.request.margin_px  # in the pixels rendered (the warp's ideal ones)
        assert mx > 0 and my > 0
        return np.asarray(image)[my : image.shape[0] - my, mx : image.shape[1] - mx]


@pytest.mark.parametrize(
    "distortion", [{"model": "opencv", "k1": -0.2}, {"model": "ptlens", "a": 0.05}, {"model": "poly3", "k1": -0.03}]
)
@pytest.mark.parametrize("mode", ["warp", "rays"])
def test_a_margin_leaves_the_frame_as_it_was(distortion, mode):
    """The lens model's radius is the frame's (Lensfun's models normalise by its size), not the
    rendered area's: the frame with a margin is the frame without one, up to the sample noise."""
    lens = {"mode": mode, "distortion": distortion}
    base = render_frame(scene(lens, spp=16)).image
    noise = np.abs(render_frame(scene(lens, spp=16, seed=12)).image - base).mean()  # another seed's
    with stage_registry.registered(Margin, before="lens_warp"):
        framed = render_frame(scene(lens, spp=16)).image
    assert framed.shape == base.shape
    assert np.abs(framed - base).mean() < 1.25 * noise, (np.abs(framed - base).mean(), noise)
