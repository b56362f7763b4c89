"""Rendering through a lens system (camera.model = "lens"): against the thin lens, against an
independent trace of the exit pupil, and for the kernel cache.

The references here are written in this file, independently of lenssim.lenssystem.pupil: the
projected solid angle of the exit pupil is measured by cosine-distributed directions from the
sensor point (uniform points of the unit disk lifted to the hemisphere: each carries π/N of
projected solid angle; Pharr et al., *PBR* 4th ed., §A.5.3), not by the plane grid the renderer
bounds its pupil with.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import lenssim
from lenssim.lenssystem.readers import load_lens
from lenssim.lenssystem.trace import trace_numpy

DGAUSS = """\
# double Gauss after US 2,673,491 (pbrt-v4-scenes' dgauss.50mm layout), one index per glass
29.475 3.76 1.67 25.2
84.83 0.12 1 25.2
19.275 4.025 1.67 23
40.77 3.275 1.699 23
12.75 5.705 1 18
0 4.5 0 17.1
-14.495 1.18 1.603 17
40.77 6.065 1.658 20
-20.385 0.19 1 20
437.065 3.22 1.717 20
-39.73 36.1 1 20
"""

# a nearly thin equi-convex singlet of n = 1.5 (no dispersion), stop just in front: f ≈ 50 mm
SINGLET = """\
0 0.01 0 4
50 0.3 1.5 4
-50 50 1 4
"""

SCENE = (
    """\
[render]
spp = {spp}
seed = 3
max_depth = 2

[camera]
model = "{model}"
resolution = [{w}, {h}]
pixel_pitch_um = {pitch}
position = [0.0, 0.0, -0.75]
look_at = [0.0, 0.0, 0.0]
focus_distance_m = 0.75
{extra}

[[objects]]
type = "rectangle"
scale = [0.15, 0.105, 1.0]
rotation_deg = [0.0, 180.0, 0.0]
"""
    'material = {{ type = "diffuse", reflectance = {{ type = "checkerboard", color0 = 0.05, color1 = 0.9, '
    "scale = [5.0, 3.5] }} }}\n"
    """
[[lights]]
type = "constant"
radiance = 1.0
"""
)


def write_scene(
    tmp_path, name="scene.toml", model="lens", w=96, h=72, pitch=20.0, spp=16, extra="", lens=DGAUSS, objects=True
):
    (tmp_path / "lens.dat").write_text(lens)
    if model == "lens":
        extra = 'lens_file = "lens.dat"\n' + extra
    text = SCENE.format(model=model, w=w, h=h, pitch=pitch, spp=spp, extra=extra)
    if not objects:
        text = text.split("[[objects]]")[0] + '[[lights]]\ntype = "constant"\nradiance = 1.0\n'
    path = tmp_path / name
    path.write_text(text)
    return path


def projected_solid_angle(prescription, sensor_point_mm, wavelength_nm, stop_radius_mm, n=400_000, seed=0):
    """∫ cos θ dω over the directions from ``sensor_point_mm`` that pass the lens (sr), by
    cosine-distributed directions towards the lens."""
    rng = np.random.default_rng(seed)
    z_rear = prescription.vertex_z_mm()[-1]
    dz = sensor_point_mm[2] - z_rear
    rear = prescription.surfaces[-1].semi_diameter_mm
    reach = math.hypot(rear + math.hypot(*sensor_point_mm[:2]), 0) / math.hypot(
        rear + math.hypot(*sensor_point_mm[:2]), dz
    )
    r = reach * np.sqrt(rng.random(n))
    phi = 2 * math.pi * rng.random(n)
    x, y = r * np.cos(phi), r * np.sin(phi)
    directions = np.column_stack([x, y, -np.sqrt(1 - x * x - y * y)])
    origins = np.tile(sensor_point_mm, (n, 1))
    _, _, alive = trace_numpy(
        prescription, wavelength_nm, origins, directions, backward=True, stop_radius=stop_radius_mm
    )
    return (
        math.pi * reach * reach * alive.mean(),
        math.pi * reach * reach * math.sqrt(alive.mean() * (1 - alive.mean()) / n),
    )


def test_relative_illumination_matches_independent_exit_pupil(tmp_path):
    """The film of a uniformly lit scene holds the relative illumination G(r)/G(0); G measured
    here by cosine-distributed directions. The working f-number is √(π/(4·G(0)))."""
    path = write_scene(tmp_path, pitch=560.0, w=64, h=48, spp=256, extra="f_number = 2.8", objects=False)
    scene = lenssim.load(path)
    lens = scene.camera.lens_system
    frame = lenssim.render(scene)
    image = frame.image.mean(axis=2)  # channel noise averages out; R, G, B differ by < 1.5 %
    g0, g0_err = projected_solid_angle(lens.prescription, (0.0, 0.0, lens.sensor_z_mm), 550.0, lens.stop_radius_mm)
    assert lens.working_f_number == pytest.approx(math.sqrt(math.pi / (4 * g0)), rel=4 * g0_err / g0 + 1e-3)
    K = scene.camera.K
    v, u = np.mgrid[0:48, 0:64]
    radius_px = np.hypot(u - K[0, 2], v - K[1, 2])
    for r_px in (0.0, 12.0, 24.0, 30.0):
        ring = np.abs(radius_px - r_px) < 1.0 if r_px else radius_px < 2.5
        g, g_err = projected_solid_angle(
            lens.prescription, (-r_px * 0.56, 0.0, lens.sensor_z_mm), 550.0, lens.stop_radius_mm, seed=1
        )
        measured = image[ring].mean()
        noise = image[ring].std() / math.sqrt(ring.sum())
        assert measured == pytest.approx(g / g0, abs=4 * noise + 4 * g_err / g0 + 0.005), r_px
    # at f/2.8 the field's edge (a 36 × 27 mm sensor) is vignetted by the glass (cat's eye):
    # below the cos⁴ law of an unvignetted pupil
    edge = image[np.abs(radius_px - 30.0) < 1.0].mean()
    theta = math.atan(30 * 0.56 / lens.efl_mm)
    assert edge < 0.9 * math.cos(theta) ** 4


def _luminance_blocks(image, block=8):
    lum = image.mean(axis=2)
    h, w = lum.shape
    return lum[: h - h % block, : w - w % block].reshape(h // block, block, w // block, block).mean(axis=(1, 3))


def test_nearly_thin_singlet_gives_the_thin_lens_image(tmp_path):
    """An equi-convex singlet 0.3 mm thick at f/16, rendered, equals the thin lens of its EFL and
    entrance pupil (same focus, same pose) up to noise."""
    lens_path = write_scene(tmp_path, "lens.toml", lens=SINGLET, extra="f_number = 16.0", spp=64, pitch=40.0)
    scene = lenssim.load(lens_path)
    efl = scene.camera.lens_system.efl_mm
    thin_path = write_scene(
        tmp_path,
        "thin.toml",
        model="thinlens",
        lens=SINGLET,
        spp=64,
        pitch=40.0,
        extra=f"focal_length_mm = {efl!r}\nf_number = 16.0",
    )
    thin = lenssim.load(thin_path)
    assert scene.camera.K[0, 0] == pytest.approx(thin.camera.K[0, 0], rel=2e-4)
    a = _luminance_blocks(lenssim.render(scene).image)
    b = _luminance_blocks(lenssim.render(thin).image)
    # per-block noise of the lens render (hero channel) measured from two seeds
    scene2 = lenssim.load(lens_path, overrides=["render.seed=11"])
    a2 = _luminance_blocks(lenssim.render(scene2).image)
    sigma = np.std(a - a2) / math.sqrt(2)
    assert np.abs(a - b).mean() < 1.5 * sigma + 2e-3
    assert np.abs(a - b).max() < 5 * sigma + 5e-3


def test_focus_fnumber_and_pose_compile_no_new_kernel(tmp_path):
    import dataclasses

    import drjit as dr

    from lenssim.rendering.renderer import Renderer

    path = write_scene(tmp_path, w=32, h=24, spp=4, extra="f_number = 4.0")
    scene = lenssim.load(path)
    renderer = Renderer(scene)
    first = lenssim.render(renderer.scene, renderer=renderer)
    changed = lenssim.load(
        path, overrides=["camera.f_number=5.6", "camera.focus_distance_m=1.5", "camera.position=0.01,0.02,-0.8"]
    )
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()
    try:
        second = lenssim.render(renderer.scene, renderer=renderer, camera=changed.camera)
        history = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history), "refocusing / stopping down compiled a kernel"
    assert not np.allclose(first.image, second.image)
    assert changed.camera.lens_system.sensor_z_mm != scene.camera.lens_system.sensor_z_mm
    assert dataclasses.asdict(changed.render) == dataclasses.asdict(scene.render)


def test_focus_breathing_and_real_focus(tmp_path):
    """Focusing nearer moves the sensor back and lengthens the image distance, so K grows; the
    sensor sits where real near-axis rays from the focus plane meet."""
    path = write_scene(tmp_path, w=32, h=24, extra="f_number = 2.8")
    far = lenssim.load(path, overrides=["camera.focus_distance_m=100"]).camera
    near = lenssim.load(path, overrides=["camera.focus_distance_m=0.5"]).camera
    assert near.lens_system.sensor_z_mm > far.lens_system.sensor_z_mm
    assert near.K[0, 0] > far.K[0, 0] * 1.05
    lens = near.lens_system
    obj_z = lens.entrance_pupil_z_mm - 500.0
    h = np.array([0.02, 0.05])
    origins = np.zeros((2, 3))
    origins[:, 2] = obj_z
    directions = np.column_stack([h, 0 * h, np.full(2, lens.entrance_pupil_z_mm - obj_z)])
    points, dirs, alive = trace_numpy(lens.prescription, 550.0, origins, directions)
    assert alive.all()
    crossing = points[:, 2] - points[:, 0] * dirs[:, 2] / dirs[:, 0]
    # spherical aberration moves the crossing by b·h²: extrapolate to h = 0 (the paraxial focus)
    b = (crossing[1] - crossing[0]) / (h[1] ** 2 - h[0] ** 2)
    paraxial = crossing[0] - b * h[0] ** 2
    assert paraxial == pytest.approx(lens.sensor_z_mm, abs=1e-6)


@pytest.mark.parametrize(
    "extra, key, words",
    [
        ("", "camera.lens_file", "is required"),
        ('lens_file = "lens.dat"\nfx_px = 100.0', "camera.fx_px", "does not apply"),
        ('lens_file = "lens.dat"\nf_number = 1.2', "camera.f_number", "wider than the lens opens"),
        ('lens_file = "lens.dat"\nfocus_distance_m = 0.02', "camera.focus_distance_m", "cannot be focused"),
        ('lens_file = "missing.dat"', "camera.lens_file", "file not found"),
        ('lens_file = "blocked.dat"', "camera.lens_file", "no ray reaches the sensor"),
    ],
)
def test_bad_lens_camera_is_one_line(tmp_path, capsys, extra, key, words):
    from lenssim.cli import main

    (tmp_path / "lens.dat").write_text(DGAUSS)
    # an element of 0.2 µm clear aperture behind the stop: nothing passes
    (tmp_path / "blocked.dat").write_text(DGAUSS.replace("-14.495 1.18 1.603 17", "-14.495 1.18 1.603 0.0002"))
    text = SCENE.format(model="lens", w=16, h=12, pitch=20.0, spp=1, extra=extra)
    if "focus_distance_m" in extra:
        text = text.replace("focus_distance_m = 0.75\n", "")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["render", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert key in err and words in err, err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_parametric_lens_passes_are_refused_with_a_lens_system(tmp_path):
    path = write_scene(tmp_path, w=16, h=12, extra="f_number = 4.0")
    with pytest.raises(lenssim.base.errors.ConfigError, match=r"lens\.distortion: does not apply to model 'lens'"):
        lenssim.load(path, overrides=["lens.distortion.model=opencv", "lens.distortion.k1=-0.1"])


def test_lens_file_needs_the_lens_model(tmp_path):
    path = write_scene(tmp_path, model="pinhole", w=16, h=12, extra='focal_length_mm = 50.0\nlens_file = "lens.dat"')
    with pytest.raises(lenssim.base.errors.ConfigError, match=r"camera\.lens_file: needs camera\.model"):
        lenssim.load(path)


def test_loaded_lens_matches_file(tmp_path):
    (tmp_path / "lens.dat").write_text(textwrap.dedent(DGAUSS))
    p = load_lens(tmp_path / "lens.dat")
    assert len(p.surfaces) == 11 and p.surfaces[5].is_stop


def spot_centroid_px(lens, K, pitch_mm, point_camera_m, wavelength_nm, n=201):
    """The centroid of the spot of a point source, traced here independently of lenssim's own
    chief-ray and spot code: a square grid of rays from the point over the entrance pupil
    (uniform in its area, as the light of a distant point is), forward through the lens to the
    focused sensor, mapped to pixels with the inversion of lenssim.lenssystem.camera."""
    z_obj = lens.entrance_pupil_z_mm - point_camera_m[2] * 1e3
    origin = np.array([point_camera_m[0] * 1e3, point_camera_m[1] * 1e3, z_obj])
    a = lens.efl_mm / lens.f_number / 2 * 1.2  # a little wider than the pupil: the stop clips
    g = np.linspace(-a, a, n)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= a * a
    aim = np.column_stack([gx[inside], gy[inside], np.full(inside.sum(), lens.entrance_pupil_z_mm)])
    points, dirs, alive = trace_numpy(
        lens.prescription, wavelength_nm, np.tile(origin, (len(aim), 1)), aim - origin, stop_radius=lens.stop_radius_mm
    )
    t = (lens.sensor_z_mm - points[alive, 2]) / dirs[alive, 2]
    x = points[alive, 0] + t * dirs[alive, 0]
    y = points[alive, 1] + t * dirs[alive, 1]
    return np.array([K[0, 2] - x.mean() / pitch_mm, K[1, 2] - y.mean() / pitch_mm]), alive.sum()


def test_point_source_centroids_match_the_traced_spots(tmp_path):
    """Small emitting spheres at several field angles: each channel's image centroid equals the
    independently traced spot centroid at that channel's wavelength within 0.05 px."""
    field = [(0.0, 0.0), (0.03, 0.0), (0.0, -0.05), (0.06, 0.04), (-0.08, -0.055)]
    spheres = "\n".join(
        f'[[objects]]\ntype = "sphere"\ncenter = [{x}, {y}, 0.0]\nradius = 0.002\n'
        'material = { type = "diffuse", reflectance = 0.0 }\nemitter = { radiance = 1.0 }\n'
        for x, y in field
    )
    (tmp_path / "lens.dat").write_text(DGAUSS)
    text = SCENE.format(
        model="lens", w=128, h=96, pitch=100.0, spp=2048, extra='lens_file = "lens.dat"\nf_number = 4.0'
    )
    text = text.split("[[objects]]")[0] + spheres
    path = tmp_path / "points.toml"
    path.write_text(text)
    scene = lenssim.load(path)
    lens, K = scene.camera.lens_system, scene.camera.K
    image = lenssim.render(scene).image
    worst = 0.0
    for x, y in field:
        camera_point = scene.camera.to_camera([[x, y, 0.0]])[0]
        for channel, wavelength in enumerate(lens.wavelengths_nm):
            expected, n_rays = spot_centroid_px(lens, K, 0.1, camera_point, wavelength)
            assert n_rays > 1000
            u0, v0 = np.round(expected).astype(int)
            win = image[v0 - 6 : v0 + 7, u0 - 6 : u0 + 7, channel].astype(np.float64)
            vv, uu = np.mgrid[v0 - 6 : v0 + 7, u0 - 6 : u0 + 7]
            measured = np.array([(win * uu).sum() / win.sum(), (win * vv).sum() / win.sum()])
            worst = max(worst, float(np.abs(measured - expected).max()))
    assert worst < 0.05, worst


@pytest.mark.parametrize("spectral", [False, True], ids=["rgb", "spectral"])
def test_sensor_electrons_use_the_real_working_f_number(tmp_path, spectral):
    """With a [sensor], a lens system's centre collects what a pinhole of the lens's real working
    f-number collects from the same radiance (its film holds radiance × relative illumination,
    1 on the axis; the working f-number is checked against an independent pupil measure above)."""
    from lenssim.frame.pipeline import render_frame

    # a constant environment of 1 W m⁻² sr⁻¹ nm⁻¹ (spectral) gives far more light than 1 per channel
    sensor = f'\n[sensor]\npreset = "sony_icx285al"\nexposure_ms = {0.01 if spectral else 1.0}\n'
    path = write_scene(tmp_path, w=32, h=24, spp=64, extra="f_number = 4.0", objects=False)
    path.write_text(
        path.read_text().replace("max_depth = 2", f"max_depth = 2\nspectral = {str(spectral).lower()}") + sensor
    )
    scene = lenssim.load(path)
    n_w = scene.camera.lens_system.working_f_number
    # > N = 4: focused at 0.75 m; near the paraxial working f-number of the corrected lens
    # (measured: real 4.2596, paraxial 4.2678)
    from lenssim.lenssystem.truth import system_truth

    paraxial = system_truth(scene.camera.lens_system)["paraxial"]["G"]["working_f_number"]
    assert n_w == pytest.approx(paraxial, rel=5e-3)
    pin = write_scene(
        tmp_path,
        "pin.toml",
        model="pinhole",
        w=32,
        h=24,
        spp=64,
        objects=False,
        extra=f"focal_length_mm = 50.0\nf_number = {n_w!r}",
    )
    pin.write_text(
        pin.read_text().replace("max_depth = 2", f"max_depth = 2\nspectral = {str(spectral).lower()}") + sensor
    )
    lens_e = float(render_frame(scene).electrons[8:16, 12:20].astype(np.float64).mean())
    pin_e = float(render_frame(lenssim.load(pin)).electrons[8:16, 12:20].astype(np.float64).mean())
    assert 2000 < pin_e < 15000  # well inside the full well (18 ke⁻)
    assert lens_e == pytest.approx(pin_e, rel=0.01)  # measured: 0.30 % RGB, 0.14 % spectral (shot and render noise)


def _spot_moments(image, centre, half):
    u0, v0 = int(round(centre[0])), int(round(centre[1]))
    win = image[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1].mean(axis=2).astype(np.float64)
    vv, uu = np.mgrid[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1]
    w = win.sum()
    cu, cv = (win * uu).sum() / w, (win * vv).sum() / w
    cov = (
        np.array(
            [
                [(win * (uu - cu) ** 2).sum(), (win * (uu - cu) * (vv - cv)).sum()],
                [(win * (uu - cu) * (vv - cv)).sum(), (win * (vv - cv) ** 2).sum()],
            ]
        )
        / w
    )
    return win, np.array([cu, cv]), cov


def _point_source(x, y, z, radius, radiance):
    return (
        f'[[objects]]\ntype = "sphere"\ncenter = [{x}, {y}, {z}]\nradius = {radius}\n'
        f'material = {{ type = "diffuse", reflectance = 0.0 }}\nemitter = {{ radiance = {radiance} }}\n'
    )


def test_bokeh_takes_the_stop_shape_and_the_cat_eye_off_axis(tmp_path):
    """A far point, defocused: on the axis its blur is the hexagonal stop (6 blades: the extent
    towards a vertex is 1/cos 30° = 1.155 that towards an edge); in the field corner the glass
    cuts it to a cat's eye, narrower along the radius than across it."""
    (tmp_path / "lens.dat").write_text(DGAUSS)
    text = SCENE.format(
        model="lens",
        w=160,
        h=120,
        pitch=20.0,
        spp=1024,
        extra='lens_file = "lens.dat"\nf_number = 2.8\naperture_blades = 6',
    )
    text = text.replace("focus_distance_m = 0.75", "focus_distance_m = 0.5").split("[[objects]]")[0]
    path = tmp_path / "bokeh.toml"
    path.write_text(text + _point_source(0.0, 0.0, 9.25, 0.01, 100.0))
    scene = lenssim.load(path)
    image = lenssim.render(scene).image
    half = 55
    win, centre, _ = _spot_moments(image, scene.camera.project([[0, 0, 9.25]])[0], half)
    corner = np.round(scene.camera.project([[0, 0, 9.25]])[0]).astype(int) - half
    from scipy.ndimage import uniform_filter

    smooth = uniform_filter(win, 5)
    mask = smooth > 0.5 * np.median(smooth[smooth > 0.2 * smooth.max()])
    vv, uu = np.nonzero(mask)
    du, dv = uu + corner[0] - centre[0], vv + corner[1] - centre[1]
    angle = np.degrees(np.arctan2(dv, du)) % 60.0
    radius = np.hypot(du, dv)
    towards_vertex = radius[(angle < 4) | (angle > 56)].max()
    towards_edge = radius[np.abs(angle - 30) < 4].max()
    # measured 1.119: the 2.7 px image of the source and the 5 px smoothing round the vertices (a
    # round stop gives 1.0, a hexagon turned by 30° 0.866)
    assert towards_vertex / towards_edge == pytest.approx(1 / math.cos(math.radians(30)), abs=0.05)
    # a point far off the axis (the corner of a 32 × 24 mm sensor, 200 µm pixels), wide open: a cat's eye
    path = write_scene(
        tmp_path, "corner.toml", w=160, h=120, pitch=200.0, spp=256, objects=False, extra="f_number = 2.05"
    )
    text = path.read_text().replace("focus_distance_m = 0.75", "focus_distance_m = 0.5").split("[[lights]]")[0]
    path.write_text(text + _point_source(-2.4, -1.6, 9.25, 0.02, 100.0))
    scene = lenssim.load(path)
    image = lenssim.render(scene).image
    _, off_centre, cov = _spot_moments(image, scene.camera.project([[-2.4, -1.6, 9.25]])[0], 12)
    offset = off_centre - scene.camera.K[:2, 2]
    radial = offset / np.linalg.norm(offset)
    tangential = np.array([-radial[1], radial[0]])
    assert np.linalg.norm(offset) > 60  # far in the field
    assert radial @ cov @ radial < 0.7 * (tangential @ cov @ tangential)  # measured 0.43
