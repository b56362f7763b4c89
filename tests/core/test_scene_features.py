"""Scene features: meshes through trimesh, Mitsuba XML base, materials, textures, lights, outputs."""

import json

import numpy as np
import pytest
from markers import make_scene
from scene_toml import CONSTANT, pinhole, scene_toml

import lenssim
from lenssim.base import exr
from lenssim.cli import main

SPHERE = {"type": "sphere"}

CAM = {
    "model": "pinhole",
    "resolution": [64, 48],
    "fx_px": 70.0,
    "fy_px": 66.0,
    "principal_point_px": [31.2, 24.9],
    "position": [1.5, 1.2, -3.0],
    "look_at": [0, 0, 0],
}


def silhouette(objects, spp=4):
    scene = make_scene(CAM, objects, spp=spp)
    img = lenssim.render(scene).image.mean(axis=2)
    return img > 0.5


def emissive(obj):
    return {**obj, "material": {"type": "diffuse", "reflectance": 0.0}, "emitter": {"radiance": 1.0}}


@pytest.mark.parametrize("suffix", ["obj", "ply", "stl", "off", "glb"])
def test_mesh_formats_match_builtin_cube(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=[2.0, 2.0, 2.0])
    path = tmp_path / f"box.{suffix}"
    box.export(path)
    placement = {"position": [0.1, -0.2, 0.3], "rotation_deg": [10.0, 25.0, 5.0], "scale": [0.6, 0.5, 0.7]}
    mesh = silhouette([emissive({"type": "mesh", "file": str(path), "face_normals": True, **placement})])
    cube = silhouette([emissive({"type": "cube", **placement})])
    assert mesh.sum() > 200
    iou = (mesh & cube).sum() / (mesh | cube).sum()
    assert iou > 0.99, iou


def test_scene_file_paths_resolve_relative_to_scene(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    sub = tmp_path / "assets"
    sub.mkdir()
    trimesh.creation.icosphere(subdivisions=2).export(sub / "ball.ply")
    scene_file = tmp_path / "s.toml"
    camera = pinhole([16, 16], [0, 0, -3], fx_px=20.0)
    mesh = {"type": "mesh", "file": "assets/ball.ply"}
    scene_file.write_text(scene_toml({"spp": 1}, camera, [mesh], [CONSTANT]))
    scene = lenssim.load(scene_file)
    assert scene.objects[0]["file"] == str(sub / "ball.ply")


def test_base_xml_scene_camera_replaced(tmp_path):
    xml = tmp_path / "base.xml"
    xml.write_text("""<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="10"/>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  <shape type="sphere"><point name="center" x="0" y="0" z="0"/><float name="radius" value="0.5"/>
    <emitter type="area"><rgb name="radiance" value="1.0"/></emitter></shape>
  <emitter type="constant"><rgb name="radiance" value="0.25"/></emitter>
</scene>""")
    scene = make_scene(CAM, [], extra={"base": str(xml)})
    result = lenssim.render(scene, spp=4)
    img = result.image.mean(axis=2)
    assert img.shape == (48, 64)  # our camera, not the XML's 8×8
    uv = lenssim.project(np.array([[0.0, 0.0, 0.0]]), result.truth)[0]
    assert img[int(round(uv[1])), int(round(uv[0]))] == pytest.approx(1.0, abs=1e-3)
    assert img[0, 0] == pytest.approx(0.25, abs=1e-3)  # the XML's environment light


L_ENV, SPHERE_R = 0.5, 0.8  # uniform environment radiance; a sphere at the origin, alone in it


def _sphere_pixels(cam):
    """Pixels fully on the sphere (all four corners' rays hit it), pixels fully off it, and the cosine
    between the pixel-centre ray and the surface normal, from the truth's K, R, t."""
    K, R, t = (np.array(cam[k], dtype=np.float64) for k in ("K", "R", "t"))
    centre = -R.T @ t
    W, H = cam["image_size"]
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)

    def hit(du, dv):
        d = np.stack([u + du, v + dv, np.ones_like(u)], -1) @ np.linalg.inv(K).T @ R  # world directions
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        b = d @ centre
        disc = b * b - (centre @ centre - SPHERE_R**2)
        normal = (centre + (-b - np.sqrt(np.maximum(disc, 0)))[..., None] * d) / SPHERE_R
        return disc > 0, -(normal * d).sum(-1)

    corners = [hit(du, dv)[0] for du in (-0.5, 0.5) for dv in (-0.5, 0.5)]
    return np.logical_and.reduce(corners), ~np.logical_or.reduce(corners), hit(0.0, 0.0)[1]


def _fresnel(cos_i, eta):
    """Unpolarised Fresnel reflectance at incidence cosine cos_i for a relative index eta (complex for a
    conductor, n + i·k): Born & Wolf, Principles of Optics, §1.5.2 and §14.2."""
    eta = np.asarray(eta, dtype=np.complex128)
    cos_t = np.sqrt(1 - (1 - cos_i**2) / eta**2)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


def _conductor_eta(name):
    import mitsuba as mi

    params = mi.traverse(mi.load_dict({"type": "conductor", "material": name}))
    return np.ravel(params["eta.value"]) + 1j * np.ravel(params["k.value"])  # Mitsuba's own data, per channel


def _check_plastic(px, cos, scale=1.0, tol=0.01):
    # smooth plastic under uniform light: the coating reflects F·L, the rest reaches the diffuse base:
    # L·(F + (1 − F)·ρ) (the internal reflections cancel by reciprocity: 1 − F_dr,ext = η²(1 − F_dr,int))
    f = _fresnel(cos, 1.49 / 1.000277)
    model = L_ENV * (f + (1 - f) * 0.4)
    assert np.ptp(px, axis=1).max() == 0  # grey
    assert (px[:, 1] / model).mean() == pytest.approx(scale, abs=tol)


def _check_conductor(px, cos, name, scale=1.0, tol=0.003):
    model = L_ENV * np.stack([_fresnel(cos, e) for e in _conductor_eta(name)], -1)
    if scale == 1.0:  # a mirror: each pixel is the environment times the conductor's Fresnel reflectance
        assert np.abs(px - model).max() < tol
    else:
        np.testing.assert_allclose(px.mean(0) / model.mean(0), scale, atol=tol)
    assert px.mean(0)[0] > px.mean(0)[1] > px.mean(0)[2]  # gold and copper: red > green > blue


def _check_checkerboard(px, cos):
    # each pixel is color0·L (grey 0.1), color1·L ([0.9, 0.2, 0.2]) or a mix across a square's edge
    assert np.array_equal(px[:, 1], px[:, 2])  # green = blue in both colours
    ratio = px[:, 0] / px[:, 1]
    assert ratio.min() > 1 - 1e-5 and ratio.max() < 4.5 + 1e-5
    grey, red = ratio < 1.01, ratio > 4.45
    assert grey.mean() > 0.25 and red.mean() > 0.25  # measured 0.37 and 0.33 of the pixels
    np.testing.assert_allclose(px[grey].mean(0), 0.1 * L_ENV, rtol=0.02)  # measured -0.2 %
    np.testing.assert_allclose(px[red].mean(0), [0.45, 0.1, 0.1], rtol=0.02)  # measured -0.6 %


# Each material on a sphere alone under a uniform environment L (path tracing to depth 64, 16 spp),
# against the radiance it must have there. Measured deviations at this seed are in the comments.
MATERIAL_CHECKS = {
    # Lambertian: ρ·L per channel (mean over 569 pixels: within 0.35 %)
    "diffuse": (
        {"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]},
        lambda px, cos: np.testing.assert_allclose(px.mean(0), [0.1, 0.25, 0.4], rtol=0.01),
    ),
    "plastic": ({"type": "plastic", "diffuse_reflectance": 0.4}, _check_plastic),  # measured -0.25 %
    # rough coating (α = 0.2): single-scattering microfacets lose energy: 6.5 % below the smooth model
    "roughplastic": (
        {"type": "roughplastic", "diffuse_reflectance": 0.4, "alpha": 0.2},
        lambda px, cos: _check_plastic(px, cos, scale=0.935, tol=0.015),
    ),
    # a gold mirror reflects the environment: per pixel L·F_Au(θ), measured max |diff| 9e-4
    "conductor": ({"type": "conductor", "material": "Au"}, lambda px, cos: _check_conductor(px, cos, "Au")),
    # rough copper (α = 0.3): 2.7-2.9 % below the smooth mirror in every channel
    "roughconductor": (
        {"type": "roughconductor", "material": "Cu", "alpha": 0.3},
        lambda px, cos: _check_conductor(px, cos, "Cu", scale=0.972, tol=0.01),
    ),
    # lossless dielectrics: whatever is reflected or refracted reaches the same environment: L (max |diff| 1.6e-3)
    "dielectric": (
        {"type": "dielectric", "int_ior": 1.5},
        lambda px, cos: np.testing.assert_allclose(px, L_ENV, atol=5e-3),
    ),
    "thindielectric": ({"type": "thindielectric"}, lambda px, cos: np.testing.assert_allclose(px, L_ENV, atol=5e-3)),
    # rough glass (α = 0.2) loses 2.7 % to single-scattering microfacets (mean 0.4867)
    "roughdielectric": (
        {"type": "roughdielectric", "alpha": 0.2},
        lambda px, cos: np.testing.assert_allclose(px.mean(0), 0.973 * L_ENV, rtol=0.01),
    ),
    "checkerboard": (
        {
            "type": "diffuse",
            "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": [0.9, 0.2, 0.2], "scale": [4, 4]},
        },
        _check_checkerboard,
    ),
}


@pytest.mark.parametrize("name", list(MATERIAL_CHECKS))
def test_materials_under_uniform_light(name):
    material, check = MATERIAL_CHECKS[name]
    scene = make_scene(
        CAM,
        [{"type": "sphere", "radius": SPHERE_R, "material": material}],
        extra={"render": {"spp": 16, "seed": 1, "max_depth": 64}, "lights": [{"type": "constant", "radiance": L_ENV}]},
    )
    result = lenssim.render(scene)
    img = result.image.astype(np.float64)
    assert np.isfinite(img).all()
    on, off, cos = _sphere_pixels(result.truth["camera"])
    assert np.abs(img[off] - L_ENV).max() < 1e-6  # the environment itself, exactly
    core = on & (cos > 0.5)  # view within 60° of the normal
    assert core.sum() > 500
    check(img[core], cos[core])


def test_bitmap_texture_and_envmap(tmp_path):
    from PIL import Image

    tex = np.zeros((8, 8, 3), np.uint8)
    tex[:, :4] = [255, 0, 0]
    tex[:, 4:] = [0, 0, 255]
    Image.fromarray(tex).save(tmp_path / "tex.png")
    env = np.full((8, 16, 3), 128, np.uint8)
    Image.fromarray(env).save(tmp_path / "env.png")
    raw = {
        "render": {"spp": 4},
        "camera": {**CAM, "position": [0, 0, -3], "look_at": [0, 0, 0]},
        "objects": [
            {
                "type": "rectangle",
                "rotation_deg": [0, 180, 0],
                "scale": 1.0,
                "material": {"type": "diffuse", "reflectance": {"type": "bitmap", "file": "tex.png"}},
            }
        ],
        "lights": [{"type": "envmap", "file": "env.png", "scale": 1.0}],
    }
    from lenssim.scene.loader import from_dict

    img = lenssim.render(from_dict(raw, base_dir=tmp_path)).image
    centre = img[24, 31]
    left, right = img[24, 20], img[24, 42]
    # Image x is world −x for this camera; one half red, the other blue.
    assert (left[0] > left[2]) != (right[0] > right[2])
    assert np.isfinite(centre).all()


def test_spot_and_directional_lights():
    base = [{"type": "rectangle", "rotation_deg": [0, 180, 0], "scale": 2.0}]
    cam = {**CAM, "position": [0, 0, -3], "look_at": [0, 0, 0]}
    spot = make_scene(
        cam,
        base,
        spp=4,
        extra={
            "lights": [
                {
                    "type": "spot",
                    "position": [0, 0, -1],
                    "look_at": [0, 0, 0],
                    "intensity": 5.0,
                    "cutoff_angle_deg": 15.0,
                }
            ]
        },
    )
    img = lenssim.render(spot).image.mean(axis=2)
    assert img[24, 31] > 0.1 and img[2, 2] == pytest.approx(0.0, abs=1e-6)  # lit centre, dark outside the cone
    sun = make_scene(
        cam, base, spp=4, extra={"lights": [{"type": "directional", "direction": [0, 0, 1], "irradiance": 2.0}]}
    )
    img = lenssim.render(sun).image.mean(axis=2)
    # A white-ish (0.5) Lambertian under irradiance E: radiance = ρ·E/π.
    assert img[24, 31] == pytest.approx(0.5 * 2.0 / np.pi, rel=1e-3)


def test_depth_map_is_z_along_optical_axis():
    cam = {
        "model": "pinhole",
        "resolution": [40, 30],
        "fx_px": 30.0,
        "position": [0.3, 0, -2.0],
        "look_at": [0.3, 0, 0],
    }
    scene = make_scene(cam, [{"type": "rectangle", "rotation_deg": [0, 180, 0], "scale": 10.0}], spp=1)
    result = lenssim.render(scene, depth=True)
    np.testing.assert_allclose(result.depth, 2.0, rtol=1e-5)  # a fronto-parallel plane: z, not ray length


def test_outputs_and_exr_header(tmp_path):
    scene_file = tmp_path / "o.toml"
    lens = {"focal_length_mm": 50, "pixel_pitch_um": 10, "f_number": 4, "focus_distance_m": 3}
    camera = pinhole([20, 10], [0, 0, -3], model="thinlens", **lens)
    text = scene_toml({"spp": 1, "depth_map": True}, camera, [SPHERE], [CONSTANT])
    scene_file.write_text('name = "outname"\n' + text)
    assert main(["render", str(scene_file), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    files = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert files == ["outname.exr", "outname.json", "outname.png"]
    truth = json.loads((tmp_path / "o" / "outname.json").read_text())
    channels, header = exr.read_exr(tmp_path / "o" / "outname.exr")
    assert channels["RGB"].shape == (10, 20, 3) and channels["RGB"].dtype == np.float32
    assert channels["Z"].shape == (10, 20)
    np.testing.assert_allclose(header["K"], truth["camera"]["K"], rtol=1e-6)
    np.testing.assert_allclose(json.loads(header["P"]), truth["camera"]["P"])
    phys = truth["camera"]["physical"]
    assert phys["aperture_diameter_m"] == pytest.approx(0.0125)
    assert phys["sensor_distance_m"] == pytest.approx(0.05 * 3 / 2.95)
    assert truth["render"]["spp"] == 1 and truth["render"]["mitsuba_version"]


def test_python_api_moved_camera_reuses_kernels():
    import drjit as dr

    from lenssim.rendering.renderer import Renderer

    scene = make_scene(CAM, [{"type": "sphere", "radius": 0.5}], spp=4, extra={"lights": [{"type": "constant"}]})
    renderer = Renderer(scene)
    first = lenssim.render(renderer.scene, renderer=renderer)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # clear
    moved = scene.camera.with_pose(scene.camera.rotation, scene.camera.translation + [0.2, 0.0, 0.0])
    second = lenssim.render(renderer.scene, renderer=renderer, camera=moved)
    history = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history), "a moved camera recompiled a kernel"
    assert not np.allclose(first.image, second.image)
    assert second.truth["camera"]["t"] != first.truth["camera"]["t"]


def test_set_override_typed_by_schema(tmp_path):
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(scene_toml({}, pinhole([16, 16], [0, 0, -3], fx_px=20.0), [SPHERE], [CONSTANT]))
    scene = lenssim.load(
        scene_file,
        overrides=[
            "camera.fx_px=25",
            "camera.position=0,1,-3",
            "render.spp=9",
            "objects.0.material.reflectance=[0.1, 0.2, 0.3]",
            "camera.model=thinlens",
            "camera.focal_length_mm=20",
            "camera.f_number=2.8",
            "camera.focus_distance_m=2.5",
        ],
    )
    assert scene.camera.fx == 25.0 and scene.render.spp == 9
    assert scene.camera.model == "thinlens" and scene.camera.f_number == pytest.approx(2.8)
    assert np.allclose(scene.camera.centre, [0, 1, -3])
    assert scene.objects[0]["material"]["reflectance"] == [0.1, 0.2, 0.3]


OUTPUTS_SCENE = 'name = "sel"\n' + scene_toml(
    {"spp": 1}, pinhole([24, 16], [0, 0, -3], fx_px=20.0), [SPHERE], [CONSTANT]
)


@pytest.mark.parametrize(
    "outputs, expect",
    [
        ("[png]", ["sel.json", "sel.png"]),
        ('["exr"]', ["sel.exr", "sel.json"]),
        ("exr,png", ["sel.exr", "sel.json", "sel.png"]),
    ],
)
def test_render_outputs_select_the_files(tmp_path, outputs, expect):
    scene_file = tmp_path / "s.toml"
    scene_file.write_text(OUTPUTS_SCENE)
    out = tmp_path / "o"
    assert main(["render", str(scene_file), "-o", str(out), "--quiet", "--set", f"render.outputs={outputs}"]) == 0
    assert sorted(p.name for p in out.iterdir()) == expect
    truth = json.loads((out / "sel.json").read_text())
    assert sorted(truth["files"].values()) == [n for n in expect if not n.endswith(".json")]


@pytest.mark.parametrize("codec", ["zip", "zips", "piz", "rle", "zstd", "htj2k", "none"])
def test_exr_codecs_are_lossless_and_recorded(tmp_path, codec):
    """Every offered codec gives back the float32 pixels bit for bit (noise, NaN and ±inf in Z)."""
    import OpenEXR

    rng = np.random.default_rng(3)
    rgb = rng.gamma(2.0, 0.3, (37, 53, 3)).astype(np.float32)
    z = rng.uniform(0.5, 9.0, (37, 53)).astype(np.float32)
    z[0, :3] = [np.inf, -np.inf, np.nan]
    path = tmp_path / f"{codec}.exr"
    exr.write_exr(path, {"RGB": rgb, "Z": z}, compression=codec)
    channels, header = exr.read_exr(path)
    assert channels["RGB"].tobytes() == rgb.tobytes() and channels["Z"].tobytes() == z.tobytes()
    assert header["compression"] == getattr(OpenEXR, exr.EXR_CODECS[codec])


def test_exr_compression_key_reaches_the_file(tmp_path):
    import OpenEXR

    scene_file = tmp_path / "s.toml"
    scene_file.write_text(OUTPUTS_SCENE)
    out = tmp_path / "o"
    assert main(["render", str(scene_file), "-o", str(out), "--quiet", "--set", "render.exr_compression=htj2k"]) == 0
    assert exr.read_exr(out / "sel.exr")[1]["compression"] == OpenEXR.HTJ2K256_COMPRESSION


def test_conductor_names_are_found_after_mitsuba_is_imported():
    """The metals come from Mitsuba's data folder whether or not Mitsuba is imported yet: once it
    is, its module is an alias extension without search locations (the first call is cached, so
    a call after the import once left the list empty and Mitsuba, not lenssim, refused a metal)."""
    import subprocess
    import sys

    code = (
        "from lenssim.base import llvm; from lenssim.scene import objects; llvm.configure_llvm(); import mitsuba; "
        "names = objects.conductor_names(); print('Au' in names, 'none' in names, len(names) > 10)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.stdout.split() == ["True", "True", "True"], (res.stdout, res.stderr)
