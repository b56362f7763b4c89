"""Scene values a loaded Mitsuba scene takes in place: no reload, no kernel recompile.

A sweep that dims a light or recolours a material need not load its scene again for every
frame. Mitsuba keeps such values as JIT variables that ``mi.traverse`` can set; kernels take
them as inputs, so a new value reuses the compiled kernels.

:func:`structure` is what must stay equal for two scenes to share one loaded scene: the
objects and lights with the *updatable* numbers replaced by their shape (``"<num>"``,
``"<vec3>"``). Updatable are only values that reach Mitsuba as plain parameters, so that a
frame updated in place is bit-identical to the same frame rendered on a freshly loaded scene
(which keeps batches byte-identical whatever order, grouping or resume renders them in):

- a material's ``reflectance``, ``diffuse_reflectance``, ``specular_reflectance``, ``alpha``
  and a checkerboard's ``color0`` / ``color1``; an area emitter's ``radiance``;
- a light's ``radiance`` / ``intensity`` / ``irradiance``; a point light's ``position``; a
  directional light's ``direction``.

Everything else stays in the structure, and a change loads the scene anew. In particular an
object's placement: Mitsuba recomputes a moved sphere's or mesh's derived data in float32
kernels, which differs from a fresh load in the last bit of some pixels (measured on the
sphere, a spot light's frame and a trimesh mesh), and would break byte-identical resumes.

:func:`update` sets the values: it builds the changed object or light alone with Mitsuba
(so Mitsuba does every conversion, e.g. RGB to a spectral variant's coefficients) and copies
its traversed parameters into the loaded scene.
"""

from __future__ import annotations

import numbers

import numpy as np

MATERIAL_KEYS = frozenset({"reflectance", "diffuse_reflectance", "specular_reflectance", "alpha"})
TEXTURE_KEYS = frozenset({"color0", "color1"})
EMITTER_KEYS = frozenset({"radiance"})
#: per light type; a point light's position and a directional light's direction are plain
#: parameters (a spot light's or an envmap's frame is recomputed inexactly, see the module doc)
LIGHT_KEYS = {
    "constant": frozenset({"radiance"}),
    "point": frozenset({"intensity", "position"}),
    "spot": frozenset({"intensity"}),
    "directional": frozenset({"irradiance", "direction"}),
    "envmap": frozenset(),
}
#: emitted quantities: a grey or an RGB value both become an RGB emitter spectrum
EMISSION_KEYS = frozenset({"radiance", "intensity", "irradiance"})


def _shape_of(value):
    """A number → "<num>", a list of n numbers → "<vecn>"; anything else is not updatable (None)."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return "<num>"
    if (
        isinstance(value, (list, tuple))
        and value
        and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)
    ):
        return f"<vec{len(value)}>"
    return None


def _masked(table: dict, keys: frozenset, nested: dict | None = None) -> dict:
    out = {}
    for k, v in table.items():
        if nested and k in nested and isinstance(v, dict):
            out[k] = nested[k](v)
        elif k in keys and _shape_of(v) is not None:
            out[k] = "<emission>" if k in EMISSION_KEYS else _shape_of(v)
        else:
            out[k] = v
    return out


def _material(mat: dict) -> dict:
    textures = {k: (lambda t: _masked(t, TEXTURE_KEYS)) for k in MATERIAL_KEYS}
    return _masked(mat, MATERIAL_KEYS, textures)


def _object(obj: dict) -> dict:
    return _masked(obj, frozenset(), {"material": _material, "emitter": lambda e: _masked(e, EMITTER_KEYS)})


def structure(scene) -> dict:
    """The scene's objects and lights with their updatable values replaced by their shape."""
    return {
        "objects": [_object(o) for o in scene.objects],
        "lights": [_masked(light, LIGHT_KEYS.get(light["type"], frozenset())) for light in scene.lights],
    }


def _plain(value):
    """A traversed parameter as a flat numpy array (a transform by its matrix), for comparison."""
    import drjit as dr

    if hasattr(type(value), "matrix"):  # the class's field: on an instance, getattr would swizzle
        value = value.matrix
    try:
        return _components(value, dr).ravel()
    except Exception:  # an object without an array form: never equal, always copied
        return None


def _components(value, dr) -> np.ndarray:
    """The value's numbers read component by component. ``dr.ravel`` would do it in one call,
    but it packs nested arrays with a (tiny) scatter kernel, compiled the first time each
    shape of value is compared: on a cold kernel cache that was the one compilation an
    in-place update caused."""
    if dr.is_array_v(value) and dr.depth_v(value) > 1:
        return np.concatenate([_components(value[i], dr).ravel() for i in range(len(value))])
    return np.asarray(value, dtype=np.float64 if not dr.is_array_v(value) else None)


def update(mi_scene, loaded, scene) -> bool:
    """Set ``mi_scene`` (loaded for the scene ``loaded``, or updated to it) to ``scene``'s values.

    Both scenes must have the same :func:`structure` (so only materials, area emitters and
    lights can differ). Returns False when a parameter the new
    values need is not in the loaded scene (then the caller must load ``scene`` anew);
    nothing is changed in that case.
    """
    import mitsuba as mi

    from lenssim.rendering import mitsuba_scene  # not at the top: it imports mitsuba (import lenssim stays free of it)

    parts = []  # (parameter prefix in the loaded scene, the changed part built alone)
    for i, (old, new) in enumerate(zip(loaded.objects, scene.objects, strict=True)):
        if old["material"] != new["material"]:
            parts.append((f"object_{i}.bsdf", mitsuba_scene.bsdf_dict(new["material"])))
        if old["emitter"] != new["emitter"]:
            parts.append((f"object_{i}.emitter", mitsuba_scene.area_emitter_dict(new["emitter"])))
    for i, (old, new) in enumerate(zip(loaded.lights, scene.lights, strict=True)):
        if old != new:
            parts.append((f"light_{i}", mitsuba_scene.light_entry(new)))
    params = mi.traverse(mi_scene)
    changes: dict = {}
    for prefix, built in parts:
        for key, value in mi.traverse(mi.load_dict(built)).items():
            name = f"{prefix}.{key}"
            if name not in params or type(params[name]) is not type(value):
                return False
            a, b = _plain(params[name]), _plain(value)
            if a is None or b is None or a.shape != b.shape or not np.array_equal(a, b):
                changes[name] = value
    for name, value in changes.items():
        params[name] = value
    params.update()
    return True
