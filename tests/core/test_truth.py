"""The truth builder is one pure function: the entries and their order, the wall time left out
for a batch, the stages' entries merged in place, its inputs untouched."""

import copy

import pytest

from lenssim import scene as scene_mod
from lenssim.frame.truth import build_truth, depth_entry, merged
from lenssim.rendering.run_info import RunInfo

RAW = {
    "render": {"spp": 4, "seed": 3},
    "camera": {
        "model": "pinhole",
        "resolution": [32, 24],
        "fx_px": 30.0,
        "principal_point_px": [15.5, 11.5],
        "position": [0.0, 0.0, -1.0],
        "look_at": [0.0, 0.0, 0.0],
    },
    "objects": [{"type": "sphere", "radius": 0.1}],
    "lens": {"distortion": {"model": "opencv", "k1": -0.1}, "vignetting": {"natural": True}},
}
RUN = RunInfo(
    variant="llvm_ad_rgb",
    spp=4,
    seed=3,
    sampler="stratified",
    samples_per_pixel_taken=4,
    n_channels=3,
    mitsuba_version="m",
    drjit_version="d",
    wall_time_s=0.25,
)


@pytest.fixture(scope="module")
def scene():
    return scene_mod.from_dict(copy.deepcopy(RAW), source="t.toml")


def test_entries_in_order(scene):
    parts = [{"sensor": {"preset": "x"}}, {"render": {"spp": 16}}]
    t = build_truth(
        scene,
        scene.camera,
        RUN,
        depth=depth_entry("through the lens distortion, green"),
        lens=scene.lens,
        parts=parts,
        batch={"index": 2, "name": "f_02", "params": {}},
    )
    assert list(t) == [
        "lenssim_version",
        "conventions",
        "scene",
        "camera",
        "render",
        "channels",
        "radiance_unit",
        "vanishing_points",
        "horizon",
        "depth",
        "lens",
        "sensor",
        "batch",
    ]
    assert list(t["render"]) == [
        "variant",
        "spp",
        "seed",
        "sampler",
        "samples_per_pixel_taken",
        "reconstruction_filter",
        "integrator",
        "max_depth",
        "mitsuba_version",
        "drjit_version",
        "lenssim_version",
        "wall_time_s",
    ]
    assert t["render"]["spp"] == 16 and t["render"]["wall_time_s"] == 0.25  # replaced in place
    assert t["scene"] == {"name": "t", "file": "t.toml"} and t["channels"] == ["R", "G", "B"]
    assert t["camera"] == scene.camera.truth()
    assert t["depth"]["definition"] == (
        "camera-space z of the surface hit by the chief ray through the pixel "
        "centre (through the lens distortion, green); inf: no surface"
    )
    assert t["lens"]["config"] == RAW["lens"] and t["lens"]["distortion"]["dist_coeffs"][0] == -0.1
    assert list(t["lens"])[-1] == "config"


def test_batch_truth_has_no_wall_time_and_no_optional_entries(scene):
    import dataclasses

    t = build_truth(scene, scene.camera, dataclasses.replace(RUN, wall_time_s=None, n_channels=1))
    assert "wall_time_s" not in t["render"] and t["channels"] == ["Y"]
    assert not {"depth", "lens", "sensor", "batch"} & set(t)
    assert depth_entry()["definition"] == (
        "camera-space z of the surface hit by the chief ray through the pixel centre; inf: no surface"
    )


def test_merge_is_in_place_for_values_and_recursive_for_dicts():
    base = {"a": {"x": 1, "y": [1, 2]}, "b": 2}
    part = {"a": {"y": [3], "z": {"k": 1}}, "c": 3}
    out = merged(base, part)
    assert out == {"a": {"x": 1, "y": [3], "z": {"k": 1}}, "b": 2, "c": 3}
    assert list(out) == ["a", "b", "c"] and list(out["a"]) == ["x", "y", "z"]
    assert base == {"a": {"x": 1, "y": [1, 2]}, "b": 2}  # inputs untouched
    part["a"]["z"]["k"] = 9
    assert out["a"]["z"]["k"] == 1  # no aliasing of the parts


def test_build_truth_is_pure(scene):
    parts = [{"lens": {"ideal_render": {"K": [[1.0]]}}}]
    before = (copy.deepcopy(parts), copy.deepcopy(scene.raw))
    a = build_truth(scene, scene.camera, RUN, lens=scene.lens, parts=parts)
    b = build_truth(scene, scene.camera, RUN, lens=scene.lens, parts=parts)
    assert a == b and a is not b and (parts, scene.raw) == before
    a["lens"]["ideal_render"]["K"][0][0] = 5.0
    assert parts[0]["lens"]["ideal_render"]["K"] == [[1.0]]
