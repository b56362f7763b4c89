"""One scene ray for all three channels of a dispersive lens system (RGB variants):
:meth:`lenssim.lenssystem.kernel.KernelLens.ray_all_channels` (multiple importance sampling over
the hero channel, kernel.py step 6).

The references are traced here channel by channel: the kernel's own backward trace with the
channel forced (the aperture sample's x squeezed into that channel's third, so each ray is traced
at that channel's wavelength with its plain weight), not the MIS weights under test. The lens is
the shipped dispersive double Gauss (lenses/dgauss50.toml), with pixels small enough (10 µm)
that its lateral colour near the corner is a visible fraction of a pixel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_system_render import DGAUSS

import lenssim

DGAUSS50 = Path(__file__).resolve().parents[2] / "lenses" / "dgauss50.toml"

SCENE = """\
[render]
spp = {spp}
seed = 3

[camera]
model = "lens"
lens_file = "{lens}"
resolution = [{w}, {h}]
pixel_pitch_um = {pitch}
f_number = 4.0
position = [0.0, 0.0, -0.75]
look_at = [0.0, 0.0, 0.0]
focus_distance_m = 0.75

[[lights]]
type = "constant"
radiance = 1.0
"""


def lens_scene(tmp_path, w=64, h=48, pitch=10.0, spp=4):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(spp=spp, lens=DGAUSS50.as_posix(), w=w, h=h, pitch=pitch))
    return lenssim.load(path)


@pytest.fixture(scope="module")
def llvm():
    """Skip where Dr.Jit has no LLVM backend (the kernel tests run the kernel on it)."""
    import drjit as dr

    if not dr.has_backend(dr.JitBackend.LLVM):
        pytest.skip("no Dr.Jit LLVM backend")


@pytest.fixture(scope="module")
def kernel(llvm, tmp_path_factory):
    """The double Gauss's kernel on a 24 × 18 mm sensor of 10 µm pixels."""
    return _kernel_lens(tmp_path_factory.mktemp("hero"), 10.0)


def _samples(k, pixel, n, rng):
    from drjit.llvm import Float

    position = (Float((pixel[0] + rng.random(n)) / k.width), Float((pixel[1] + rng.random(n)) / k.height))
    return position, (Float(rng.random(n)), Float(rng.random(n)))


def _edge_radiance(origin, direction, x_edge_m):
    """A bright half-plane: 1 where the camera-frame ray meets z = 0.75 m at x > x_edge_m."""
    o = [np.array(c, np.float64) for c in origin]
    d = [np.array(c, np.float64) for c in direction]
    t = (0.75 - o[2]) / np.where(d[2] > 0, d[2], 1.0)
    return ((o[0] + t * d[0]) > x_edge_m).astype(np.float64)


def _channel_reference(k, pixel, channel, n, rng, x_edge_m):
    """(mean, standard error) of channel ``channel``'s pixel value traced at its own wavelength."""
    position, (ax, ay) = _samples(k, pixel, n, rng)
    forced = ((ax + channel) / 3.0, ay)
    origin, direction, weight, traced = k.ray(position, forced, "rgb")
    assert np.all(np.array(traced) == channel)
    value = np.array(weight, np.float64) * _edge_radiance(origin, direction, x_edge_m)
    return value.mean(), value.std() / np.sqrt(n)


def test_all_channels_weights_match_each_channel_traced_alone(kernel):
    """Near the corner of the double Gauss's field, with a sharp edge in the scene where the
    lateral colour puts it, each channel's MIS estimate (one hero ray per sample) equals the
    channel traced alone to within 4 standard errors, while the three channels differ by many
    (so a kernel that gave every channel the hero's value, or one channel's, would fail)."""
    rng = np.random.default_rng(5)
    pixel = (2200, 1650)  # 0.84 of the way to the corner
    n = 1_000_000
    # the edge through the G chief ray's scene point of this pixel
    position, aperture = _samples(kernel, pixel, 200_000, rng)
    origin, direction, weight, _ = kernel.ray(position, ((aperture[0] + 1.0) / 3.0, aperture[1]), "rgb")
    o = [np.array(c, np.float64) for c in origin]
    d = [np.array(c, np.float64) for c in direction]
    alive = np.array(weight) > 0
    x_edge = float(np.median((o[0] + (0.75 - o[2]) / d[2] * d[0])[alive]))
    refs = [_channel_reference(kernel, pixel, c, n, rng, x_edge) for c in range(3)]
    position, aperture = _samples(kernel, pixel, n, rng)
    origin, direction, weights = kernel.ray_all_channels(position, aperture)
    radiance = _edge_radiance(origin, direction, x_edge)
    for c in range(3):
        value = np.array(weights[c], np.float64) * radiance
        mean, se = value.mean(), value.std() / np.sqrt(n)
        ref, ref_se = refs[c]
        assert abs(mean - ref) < 4.0 * np.hypot(se, ref_se), (c, mean, ref, se, ref_se)
    spread = max(r[0] for r in refs) - min(r[0] for r in refs)
    assert spread > 20.0 * max(r[1] for r in refs), refs


def _kernel_lens(tmp_path, pitch_um, lens_path=DGAUSS50):
    from lenssim.lens.xp import dr_math
    from lenssim.lenssystem.kernel import KernelLens

    w, h = int(24000 / pitch_um), int(18000 / pitch_um)  # a 24 × 18 mm sensor
    path = tmp_path / f"scene_{pitch_um:g}.toml"
    path.write_text(SCENE.format(spp=1, lens=Path(lens_path).as_posix(), w=w, h=h, pitch=pitch_um))
    cam = lenssim.load(path).camera
    return KernelLens(cam.lens_system, cam.width, cam.height, cam.K, cam.pixel_pitch_m, dr_math("llvm"))


def test_colour_variance_near_that_of_an_achromatic_lens_for_large_pixels(llvm, tmp_path):
    """Under uniform radiance and 250 µm pixels (far above the double Gauss's chromatic blur at
    f/4), each channel's weight varies about as much as the hero's own weight does (the noise of a
    lens without colour, its vignetting included): within 1.3× (measured 1.13–1.14× at the
    centre, mid-field and corner), where one channel per ray with weight 3 gives ≈ 9×."""
    k = _kernel_lens(tmp_path, 250.0)
    rng = np.random.default_rng(7)
    for pixel in ((48, 36), (72, 54), (93, 69)):
        position, aperture = _samples(k, pixel, 300_000, rng)
        _, _, hero_weight, hero = k.ray(position, aperture, "rgb")
        _, _, weights = k.ray_all_channels(position, aperture)
        w = np.array(hero_weight, np.float64)
        achromatic = w.var()
        one_channel = np.mean([(3.0 * w * (np.array(hero) == c)).var() for c in range(3)])
        all_channels = np.mean([np.array(x, np.float64).var() for x in weights])
        assert all_channels < 1.3 * achromatic, (pixel, all_channels / achromatic)
        assert one_channel > 5.0 * achromatic, (pixel, one_channel / achromatic)


def _chroma_over_green(image):
    """Var(R − G) + Var(B − G) over Var(G) of the frame's pixels (away from the corners)."""
    centre = image[6:-6, 8:-8].astype(np.float64)
    green = centre[..., 1].var()
    assert green > 0.0
    return ((centre[..., 0] - centre[..., 1]).var() + (centre[..., 2] - centre[..., 1]).var()) / green


def test_render_draws_all_channels_from_each_ray(tmp_path):
    """A rendered dispersive lens system under uniform radiance, 300 µm pixels, 4 spp: the colour
    noise across pixels is well below the green channel's own noise (measured 0.46–0.56 of it over
    three seeds; one channel per ray with weight 3 gave 4.7–4.8)."""
    scene = lens_scene(tmp_path, w=48, h=36, pitch=300.0, spp=4)
    ratio = _chroma_over_green(lenssim.render(scene).image)
    assert ratio < 1.0, ratio


ACHROMATIC = DGAUSS  # one index per glass: no dispersion


def test_lens_without_dispersion_gives_every_channel_the_same_ray(tmp_path):
    """Without dispersion the three channels' rays are one ray: every pixel's R, G and B are equal
    (one channel per ray with weight 3 made them differ by the sampling noise)."""
    (tmp_path / "achromatic.dat").write_text(ACHROMATIC)
    path = tmp_path / "achromatic.toml"
    path.write_text(SCENE.format(spp=4, lens=(tmp_path / "achromatic.dat").as_posix(), w=48, h=36, pitch=300.0))
    image = lenssim.render(lenssim.load(path)).image
    assert image[..., 1].std() > 0.0
    np.testing.assert_array_equal(image[..., 0], image[..., 1])
    np.testing.assert_array_equal(image[..., 2], image[..., 1])
