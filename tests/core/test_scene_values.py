"""Materials, area emitters and lights changed in place on a loaded scene (lenssim.rendering.scene_values):
the same pixels as a freshly loaded scene, bit for bit, with no reload and no kernel compiled."""

import numpy as np
import pytest
from scene_toml import DIFFUSE_RED, DIM, POINT_8, checker, scene_toml

import lenssim
from lenssim.rendering.renderer import Renderer

SCENE = "\n" + scene_toml(
    {"spp": 2, "seed": 4},
    {"resolution": [48, 32], "fx_px": 45.0, "position": [0, 0.5, -3], "look_at": [0, 0, 0]},
    objects=[
        {"type": "sphere", "radius": 0.5, "material": DIFFUSE_RED},
        {
            "type": "cube",
            "position": [1, 0, 0],
            "scale": 0.3,
            "material": {"type": "roughplastic", "diffuse_reflectance": 0.5},
        },
        {
            "type": "rectangle",
            "position": [0, 1.2, 0],
            "rotation_deg": [90, 0, 0],
            "scale": 0.3,
            "emitter": {"radiance": 3.0},
        },
        {
            "type": "rectangle",
            "position": [0, 0, 1],
            "rotation_deg": [0, 180, 0],
            "scale": 3,
            "material": checker(0.1, 0.8, (4, 4)),
        },
    ],
    lights=[
        POINT_8,
        DIM,
        {"type": "directional", "direction": [0, -1, 1], "irradiance": 0.5},
        {"type": "spot", "position": [0, 2, -2], "look_at": [0, 0, 0], "intensity": 5.0},
    ],
)

CHANGES = [
    ["objects.0.material.reflectance=[0.2, 0.7, 0.4]"],
    ["objects.1.material.diffuse_reflectance=0.25", "objects.1.material.alpha=0.3"],
    ['objects.3.material.reflectance={type="checkerboard", color0=0.3, color1=0.6, scale=[4, 4]}'],
    ["objects.2.emitter.radiance=[5, 4, 2]"],
    ["lights.0.intensity=12", "lights.0.position=[-1, 2.5, -2]"],
    ["lights.1.radiance=0.3", "lights.2.irradiance=1.5", "lights.2.direction=[0.3, -1, 1]", "lights.3.intensity=9"],
]


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    path = tmp_path_factory.mktemp("sv") / "scene.toml"
    path.write_text(SCENE)
    base = lenssim.load(path)
    renderer = Renderer(base)
    lenssim.render(renderer.scene, renderer=renderer)
    return base, renderer


def _jit_kernels(render):
    """Run ``render()`` and return (its result, the JIT kernels it launched)."""
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # clear
    try:
        result = render()
        return result, [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


@pytest.mark.parametrize("change", CHANGES, ids=lambda c: c[0].split("=")[0])
def test_changed_values_render_as_a_fresh_load(loaded, change):
    """The first update of a kind may compile Mitsuba's own one-element parameter kernel
    (e.g. roughplastic's 1/eta² and sampling weight, computed in C++ at load but in a JIT
    kernel on update); it is value-independent, so it is compiled once per process, or
    loaded from the disk cache ($HOME/.drjit). The render kernels are never compiled again,
    and a later update of the same values compiles nothing at all."""
    base, renderer = loaded
    scene = base.with_overrides(change)
    assert renderer.accepts(scene)
    fresh = lenssim.render(scene, renderer=Renderer(scene)).image
    first, history = _jit_kernels(lambda: lenssim.render(scene, renderer=renderer).image)
    compiled = [k for k in history if not k["cache_hit"]]
    assert all(k["size"] == 1 for k in compiled), f"a changed value recompiled a render kernel: {compiled}"
    assert not np.array_equal(first, lenssim.render(base, renderer=renderer).image)  # the change shows
    again, history = _jit_kernels(lambda: lenssim.render(scene, renderer=renderer).image)
    assert first.tobytes() == fresh.tobytes() and again.tobytes() == fresh.tobytes()
    assert renderer.loads == 1
    assert history and all(k["cache_hit"] for k in history), "a changed value recompiled a kernel"


@pytest.mark.parametrize(
    "change",
    [
        ["objects.0.position=[0.1, 0, 0]"],
        ["objects.1.rotation_deg=[0, 20, 0]"],
        ["objects.1.material.int_ior=1.6"],
        ["lights.3.look_at=[0.2, 0, 0]"],
        ["objects.0.material.reflectance=0.5"],
    ],
)
def test_other_changes_need_a_new_load(loaded, change):
    """Placement, an index of refraction, a spot light's aim, a colour turning into a grey
    (another Mitsuba type): not updated in place, so a batch loads the scene for them."""
    base, renderer = loaded
    assert not renderer.accepts(base.with_overrides(change))
