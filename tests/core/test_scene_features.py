"""Scene features: meshes through trimesh, Mitsuba XML base, materials, textures, lights, outputs."""

import json

import numpy as np
import pytest

import lenssim
from lenssim import io
from lenssim.cli import main
from markers import make_scene

CAM = {"model": "pinhole", "resolution": [64, 48], "fx_px": 70.0, "fy_px": 66.0, "principal_point_px": [31.2, 24.9],
       "position": [1.5, 1.2, -3.0], "look_at": [0, 0, 0]}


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
    scene_file.write_text("""
[render]
spp = 1
[camera]
resolution = [16, 16]
fx_px = 20.0
position = [0, 0, -3]
look_at = [0, 0, 0]
[[objects]]
type = "mesh"
file = "assets/ball.ply"
[[lights]]
type = "constant"
""")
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


@pytest.mark.parametrize("material", [
    {"type": "diffuse", "reflectance": [0.2, 0.5, 0.8]},
    {"type": "plastic", "diffuse_reflectance": 0.4},
    {"type": "roughplastic", "diffuse_reflectance": 0.4, "alpha": 0.2},
    {"type": "conductor", "material": "Au"},
    {"type": "roughconductor", "material": "Cu", "alpha": 0.3},
    {"type": "dielectric", "int_ior": 1.5},
    {"type": "roughdielectric", "alpha": 0.2},
    {"type": "thindielectric"},
    {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": 0.1, "color1": [0.9, 0.2, 0.2], "scale": [4, 4]}},
])
def test_materials_render(material):
    scene = make_scene(CAM, [{"type": "sphere", "radius": 0.8, "material": material},
                             {"type": "rectangle", "position": [0, -0.8, 0], "rotation_deg": [-90, 0, 0], "scale": 3.0}],
                       spp=4, extra={"lights": [{"type": "constant", "radiance": 0.5},
                                                {"type": "point", "position": [2, 3, -2], "intensity": 10.0}]})
    img = lenssim.render(scene).image
    assert np.isfinite(img).all() and img.max() > 0.05


def test_bitmap_texture_and_envmap(tmp_path):
    from PIL import Image

    tex = np.zeros((8, 8, 3), np.uint8)
    tex[:, :4] = [255, 0, 0]
    tex[:, 4:] = [0, 0, 255]
    Image.fromarray(tex).save(tmp_path / "tex.png")
    env = np.full((8, 16, 3), 128, np.uint8)
    Image.fromarray(env).save(tmp_path / "env.png")
    raw = {"render": {"spp": 4}, "camera": {**CAM, "position": [0, 0, -3], "look_at": [0, 0, 0]},
           "objects": [{"type": "rectangle", "rotation_deg": [0, 180, 0], "scale": 1.0,
                        "material": {"type": "diffuse", "reflectance": {"type": "bitmap", "file": "tex.png"}}}],
           "lights": [{"type": "envmap", "file": "env.png", "scale": 1.0}]}
    from lenssim.scene import from_dict

    img = lenssim.render(from_dict(raw, base_dir=tmp_path)).image
    centre = img[24, 31]
    left, right = img[24, 20], img[24, 42]
    # Image x is world −x for this camera; one half red, the other blue.
    assert (left[0] > left[2]) != (right[0] > right[2])
    assert np.isfinite(centre).all()


def test_spot_and_directional_lights():
    base = [{"type": "rectangle", "rotation_deg": [0, 180, 0], "scale": 2.0}]
    cam = {**CAM, "position": [0, 0, -3], "look_at": [0, 0, 0]}
    spot = make_scene(cam, base, spp=4, extra={"lights": [{"type": "spot", "position": [0, 0, -1], "look_at": [0, 0, 0],
                                                           "intensity": 5.0, "cutoff_angle_deg": 15.0}]})
    img = lenssim.render(spot).image.mean(axis=2)
    assert img[24, 31] > 0.1 and img[2, 2] == pytest.approx(0.0, abs=1e-6)  # lit centre, dark outside the cone
    sun = make_scene(cam, base, spp=4, extra={"lights": [{"type": "directional", "direction": [0, 0, 1], "irradiance": 2.0}]})
    img = lenssim.render(sun).image.mean(axis=2)
    # A white-ish (0.5) Lambertian under irradiance E: radiance = ρ·E/π.
    assert img[24, 31] == pytest.approx(0.5 * 2.0 / np.pi, rel=1e-3)


def test_depth_map_is_z_along_optical_axis():
    cam = {"model": "pinhole", "resolution": [40, 30], "fx_px": 30.0, "position": [0.3, 0, -2.0], "look_at": [0.3, 0, 0]}
    scene = make_scene(cam, [{"type": "rectangle", "rotation_deg": [0, 180, 0], "scale": 10.0}], spp=1)
    result = lenssim.render(scene, depth=True)
    np.testing.assert_allclose(result.depth, 2.0, rtol=1e-5)  # a fronto-parallel plane: z, not ray length


def test_outputs_and_exr_header(tmp_path):
    scene_file = tmp_path / "o.toml"
    scene_file.write_text("""
name = "outname"
[render]
spp = 1
depth_map = true
[camera]
model = "thinlens"
resolution = [20, 10]
focal_length_mm = 50
pixel_pitch_um = 10
f_number = 4
focus_distance_m = 3
position = [0, 0, -3]
look_at = [0, 0, 0]
[[objects]]
type = "sphere"
[[lights]]
type = "constant"
""")
    assert main(["render", str(scene_file), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    files = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert files == ["outname.exr", "outname.json", "outname.png"]
    truth = json.loads((tmp_path / "o" / "outname.json").read_text())
    channels, header = io.read_exr(tmp_path / "o" / "outname.exr")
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

    from lenssim.renderer import Renderer

    scene = make_scene(CAM, [{"type": "sphere", "radius": 0.5}], spp=4, extra={"lights": [{"type": "constant"}]})
    renderer = Renderer(scene)
    first = renderer.render()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()  # clear
    moved = scene.camera.with_pose(scene.camera.rotation, scene.camera.translation + [0.2, 0.0, 0.0])
    second = renderer.render(camera=moved)
    history = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history), "a moved camera recompiled a kernel"
    assert not np.allclose(first.image, second.image)
    assert second.truth["camera"]["t"] != first.truth["camera"]["t"]


def test_set_override_typed_by_schema(tmp_path):
    scene_file = tmp_path / "s.toml"
    scene_file.write_text("""
[camera]
resolution = [16, 16]
fx_px = 20.0
position = [0, 0, -3]
look_at = [0, 0, 0]
[[objects]]
type = "sphere"
[[lights]]
type = "constant"
""")
    scene = lenssim.load(scene_file, overrides=["camera.fx_px=25", "camera.position=0,1,-3", "render.spp=9",
                                                "objects.0.material.reflectance=[0.1, 0.2, 0.3]",
                                                "camera.model=thinlens", "camera.focal_length_mm=20",
                                                "camera.f_number=2.8", "camera.focus_distance_m=2.5"])
    assert scene.camera.fx == 25.0 and scene.render.spp == 9
    assert scene.camera.model == "thinlens" and scene.camera.f_number == pytest.approx(2.8)
    assert np.allclose(scene.camera.centre, [0, 1, -3])
    assert scene.objects[0]["material"]["reflectance"] == [0.1, 0.2, 0.3]


OUTPUTS_SCENE = """
name = "sel"
[render]
spp = 1
[camera]
resolution = [24, 16]
fx_px = 20.0
position = [0, 0, -3]
look_at = [0, 0, 0]
[[objects]]
type = "sphere"
[[lights]]
type = "constant"
"""


@pytest.mark.parametrize("outputs, expect", [
    ("[png]", ["sel.json", "sel.png"]),
    ('["exr"]', ["sel.exr", "sel.json"]),
    ("exr,png", ["sel.exr", "sel.json", "sel.png"]),
])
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
    io.write_exr(path, {"RGB": rgb, "Z": z}, compression=codec)
    channels, header = io.read_exr(path)
    assert channels["RGB"].tobytes() == rgb.tobytes() and channels["Z"].tobytes() == z.tobytes()
    assert header["compression"] == getattr(OpenEXR, io.EXR_CODECS[codec])


def test_exr_compression_key_reaches_the_file(tmp_path):
    import OpenEXR

    scene_file = tmp_path / "s.toml"
    scene_file.write_text(OUTPUTS_SCENE)
    out = tmp_path / "o"
    assert main(["render", str(scene_file), "-o", str(out), "--quiet", "--set", "render.exr_compression=htj2k"]) == 0
    assert io.read_exr(out / "sel.exr")[1]["compression"] == OpenEXR.HTJ2K256_COMPRESSION
