"""Optical flow (``render.aovs = ["flow"]``, issue 25; :mod:`lenssim.frame.flow`) against analytic truth.

References (analytic, independent of lenssim's motion and projection code): a textured plane
z = Z_PLANE (world); the camera pans and dollies at constant velocity, so its pose at time t is
R(t) = exp([ω]× t)·R₀, C(t) = C₀ + v·t (scipy's rotation vector). A pixel's point is where the ray
C(t) + s·R(t)ᵀK⁻¹(u, v, 1) meets the plane; the flow is K·R(t')(X − C(t')) / z − (u, v) at the
other frame's time t' (global shutter: the reference times, middle of the exposure). The rolling
shutter's reference solves the row ↔ time equation by bisection with exact poses. The occluder is
a square at z = 1.5: a plane point is hidden in the other frame when the segment from C(t') to it
crosses the square. Tolerances are the issue's (0.01 px; forward + backward ~1e-6 px); the errors
measured are given per test.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import lenssim
from lenssim.base.exr import read_exr
from lenssim.cli import main

Z_PLANE = 3.0
W, H = 64, 48
K = np.array([[60.0, 0.0, 31.7], [0.0, 60.0, 23.4], [0.0, 0.0, 1.0]])
OMEGA_DEG = np.array([0.0, 100.0, 20.0])  # pan (about world y) and roll
VELOCITY = np.array([0.3, 0.0, 2.0])  # sideways and a dolly towards the plane
INTERVAL_MS = 40.0
EXPOSURE_MS = 2.0
OCCLUDER = {"centre": np.array([0.2, 0.1, 1.5]), "half": 0.15}


def plane(**extra):
    return {
        "type": "rectangle",
        "position": [0.0, 0.0, Z_PLANE],
        "scale": 20.0,
        "rotation_deg": [0.0, 180.0, 0.0],
        "material": {"type": "diffuse", "reflectance": {"type": "checkerboard", "color0": 0.2, "color1": 0.7}},
        **extra,
    }


def occluder():
    return {
        "type": "rectangle",
        "position": [float(c) for c in OCCLUDER["centre"]],
        "scale": OCCLUDER["half"],
        "rotation_deg": [0.0, 180.0, 0.0],
        "material": {"type": "diffuse", "reflectance": 0.9},
    }


@pytest.fixture
def slow_turn(monkeypatch):
    """A slower turn for the rolling-shutter tests (tilt 40°/s, pan 60°/s): the module's
    OMEGA_DEG, which the exact poses read, for the one test."""
    monkeypatch.setattr(sys.modules[__name__], "OMEGA_DEG", np.array([40.0, 60.0, 0.0]))


def camera(shutter=None, motion=True, omega=OMEGA_DEG, velocity=VELOCITY):
    cam = {
        "model": "pinhole",
        "resolution": [W, H],
        "fx_px": float(K[0, 0]),
        "fy_px": float(K[1, 1]),
        "principal_point_px": [float(K[0, 2]), float(K[1, 2])],
        "position": [0.0, 0.0, 0.0],
        "look_at": [0.0, 0.0, 1.0],
        "shutter": shutter or {"type": "global", "exposure_ms": EXPOSURE_MS},
    }
    if motion:
        cam["motion"] = {
            "angular_velocity_deg_s": [float(w) for w in omega],
            "linear_velocity_m_s": [float(x) for x in velocity],
        }
    return cam


def scene_of(cam, objects, aovs=("flow",), lens=None, **render):
    from markers import make_scene

    extra = {"lights": [{"type": "constant", "radiance": 1.0}]}
    if lens:
        extra["lens"] = lens
    scene = make_scene(cam, objects, spp=1, extra=extra)
    overrides = [f"render.aovs={json.dumps(list(aovs))}", f"render.flow_interval_ms={INTERVAL_MS}"]
    return scene.with_overrides(overrides + [f"render.{k}={json.dumps(v)}" for k, v in render.items()])


@pytest.fixture(autouse=True)
def _markers_on_path(monkeypatch):
    import pathlib
    import sys

    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).resolve().parents[1] / "core"))
    yield
    sys.modules.pop("markers", None)


# -- the analytic reference ------------------------------------------------------------------
R0_WC = np.diag([-1.0, -1.0, 1.0])  # camera → world at t = 0: looking down +z, world y up (checked below)


def pose(t):
    """(R world → camera (N, 3, 3), centre (N, 3)) at times t (N,), exactly."""
    t = np.atleast_1d(np.asarray(t, np.float64))
    R_wc = Rotation.from_rotvec(t[:, None] * np.radians(OMEGA_DEG)).as_matrix() @ R0_WC
    return np.transpose(R_wc, (0, 2, 1)), t[:, None] * VELOCITY


def pixels():
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    return np.stack([u.ravel(), v.ravel()], -1)


def plane_points(uv, t):
    """Where the pixels' rays at times t (N,) meet the plane z = Z_PLANE."""
    R, C = pose(t)
    d_cam = np.concatenate([uv, np.ones((len(uv), 1))], 1) @ np.linalg.inv(K).T
    d = np.einsum("nji,nj->ni", R, d_cam)
    s = (Z_PLANE - C[:, 2]) / d[:, 2]
    return C + s[:, None] * d


def project(X, t):
    R, C = pose(t)
    x = np.einsum("nij,nj->ni", R, X - C)
    p = x @ K.T
    return p[:, :2] / p[:, 2:]


def t_ref(open_ms=0.0):
    return (open_ms + 0.5 * EXPOSURE_MS) * 1e-3


def inside(uv):
    return (uv[:, 0] >= -0.5) & (uv[:, 0] <= W - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= H - 0.5)


def hidden_by_occluder(X, t):
    """The segment from the camera centre at t to X crosses the occluder square."""
    _, C = pose(t)
    s = (OCCLUDER["centre"][2] - C[:, 2]) / (X[:, 2] - C[:, 2])
    Y = C + s[:, None] * (X - C)
    off = np.abs(Y[:, :2] - OCCLUDER["centre"][:2]).max(axis=1)
    return (s > 0) & (s < 1) & (off < OCCLUDER["half"]), np.abs(off - OCCLUDER["half"])


# -- the tests -------------------------------------------------------------------------------
def test_forward_and_backward_flow_equal_the_analytic_reprojection_over_a_plane():
    """Pan (100°/s) and dolly (2 m/s) over a textured plane, global shutter, frames 40 ms apart:
    flow to the next and the previous frame within 0.01 px of the analytic reprojection
    (measured 3.5e-7 px); every pixel stays inside, so all are visible
    (code 0); the truth lists the planes with their other frames' times."""
    scene = scene_of(camera(), [plane()])
    assert np.allclose(scene.camera.rotation.T, R0_WC)
    frame = lenssim.render(scene)
    uv = pixels()
    X = plane_points(uv, np.full(len(uv), t_ref()))
    for name, t_other in (("forward", t_ref(INTERVAL_MS)), ("backward", t_ref(-INTERVAL_MS))):
        expected = project(X, np.full(len(uv), t_other)) - uv
        got = frame.aovs[f"flow_{name}"].reshape(-1, 2).astype(np.float64)
        keep = inside(expected + uv)
        assert keep.mean() > 0.8
        err = np.abs(got[keep] - expected[keep]).max()
        assert err <= 0.01, (name, err)
        assert np.abs(expected).max() > 3.0  # the motion is several pixels
        codes = frame.aovs[f"occlusion_{name}"].reshape(-1)
        assert np.array_equal(codes, np.where(keep, 0, 2))
        entry = frame.truth["aovs"][f"flow_{name}"]
        assert entry["channels"] == [f"flow_{name}.X", f"flow_{name}.Y"] and entry["unit"] == "px"
        assert entry["other_frame"]["reference_time_s"] == pytest.approx(t_other, abs=1e-15)
        assert frame.truth["aovs"][f"occlusion_{name}"]["codes"]["1"].startswith("hidden")


def test_forward_plus_backward_is_zero_where_visible_in_both():
    """Two consecutive frames of a camera moving sideways by exactly 2 px per frame over the plane:
    frame k's forward flow plus frame k+1's backward flow at the pixel it lands on is 0 within 1e-5
    px (measured 4.8e-7 px); with pan and dolly (flow not on the pixel grid) the
    backward flow is read bilinearly at p + F(p): 0 within 0.01 px (measured 3.1e-4 px, the
    interpolation's own error)."""
    speed = 2.0 * Z_PLANE / K[0, 0] / (INTERVAL_MS * 1e-3)  # 2 px per frame at the plane
    cam = camera(omega=np.zeros(3), velocity=np.array([speed, 0.0, 0.0]))
    first = lenssim.render(scene_of(cam, [plane()]))
    second = lenssim.render(scene_of(cam, [plane()]).with_overrides([f"camera.shutter.open_ms={INTERVAL_MS}"]))
    forward = first.aovs["flow_forward"].astype(np.float64)
    backward = second.aovs["flow_backward"].astype(np.float64)
    # the camera moves to world +x, camera −x: the plane moves 2 px to the right in the image
    assert np.allclose(forward[..., 0], 2.0, atol=1e-4) and np.allclose(forward[..., 1], 0.0, atol=1e-4)
    total = forward[:, :-2] + backward[:, 2:]
    assert np.abs(total).max() <= 1e-5
    both = (first.aovs["occlusion_forward"][:, :-2] == 0) & (second.aovs["occlusion_backward"][:, 2:] == 0)
    assert both.all()
    # pan and dolly: the backward flow read at p + F(p)
    first = lenssim.render(scene_of(camera(), [plane()]))
    second = lenssim.render(scene_of(camera(), [plane()]).with_overrides([f"camera.shutter.open_ms={INTERVAL_MS}"]))
    F = first.aovs["flow_forward"].reshape(-1, 2).astype(np.float64)
    q = pixels() + F
    ok = (first.aovs["occlusion_forward"].reshape(-1) == 0) & (q >= 0).all(1) & (q[:, 0] < W - 1) & (q[:, 1] < H - 1)
    B = second.aovs["flow_backward"].astype(np.float64)
    i, j = np.floor(q[ok, 1]).astype(int), np.floor(q[ok, 0]).astype(int)
    a, b = (q[ok, 1] - i)[:, None], (q[ok, 0] - j)[:, None]
    Bq = (1 - a) * ((1 - b) * B[i, j] + b * B[i, j + 1]) + a * ((1 - b) * B[i + 1, j] + b * B[i + 1, j + 1])
    assert np.abs(F[ok] + Bq).max() <= 0.01


def test_occlusion_mask_is_exactly_the_hidden_and_leaving_pixels():
    """A square in front of the plane: the plane's pixels whose point it hides in the other frame
    are code 1, those whose reprojection leaves [−½, W − ½] × [−½, H − ½] code 2, the rest 0,
    pixel for pixel (a disagreement allowed only where the segment passes within 1e-6 m of the
    square's edge: none measured)."""
    frame = lenssim.render(scene_of(camera(), [plane(), occluder()], aovs=("flow", "instance")))
    uv = pixels()
    on_plane = frame.aovs["instance"].reshape(-1) == 1
    on_square = frame.aovs["instance"].reshape(-1) == 2
    assert on_square.sum() > 50
    X_plane = plane_points(uv, np.full(len(uv), t_ref()))
    hidden_total = 0
    for name, t_other in (("forward", t_ref(INTERVAL_MS)), ("backward", t_ref(-INTERVAL_MS))):
        ts = np.full(len(uv), t_other)
        codes = frame.aovs[f"occlusion_{name}"].reshape(-1)
        leaves = ~inside(project(X_plane, ts))
        hidden, margin = hidden_by_occluder(X_plane, ts)
        expected = np.where(leaves, 2, np.where(hidden, 1, 0))
        edge = margin < 1e-6
        bad = on_plane & (codes != expected) & ~edge
        assert not bad.any(), (name, np.flatnonzero(bad)[:10])
        hidden_total += (codes[on_plane] == 1).sum()
        # the square's own pixels: nothing is in front of it
        assert set(np.unique(codes[on_square])) <= {0, 2}
        assert (codes[on_square] == 0).any()
    assert hidden_total > 5  # the square hides some of the plane


def test_rolling_shutter_uses_the_time_of_the_row_the_point_lands_on(slow_turn):
    """A rolling shutter (500 µs per line, 23.5 ms readout) while the camera tilts and pans: each
    pixel's point comes from its own row's time (its position projects back to the pixel centre
    through the frame's rolling truth, measured 1e-5 px), and its forward flow lands on the row whose time
    gives that very projection: within 0.01 px of the fixed point solved by bisection with exact
    poses (measured 3.2e-6 px); the truth records the fixed point's steps (≤ 8, measured 6) and last move."""
    delay = 500e-6
    shutter = {"type": "rolling", "exposure_ms": 1.0, "line_delay_us": delay * 1e6}
    frame = lenssim.render(scene_of(camera(shutter=shutter, omega=OMEGA_DEG), [plane()], aovs=("flow", "position")))
    uv = pixels()
    t_row = uv[:, 1] * delay + 0.5e-3
    # each pixel's chief ray left the camera at its row's time: its point projects back to the
    # pixel centre through the frame's own (rolling) truth, and lies where the analytic ray meets the plane
    position = frame.aovs["position"].reshape(-1, 3).astype(np.float64)
    assert np.abs(lenssim.project(position, frame.truth) - uv).max() <= 1e-3
    assert np.abs(position - plane_points(uv, t_row)).max() <= 1e-5
    X = plane_points(uv, t_row)
    lo, hi = np.full(len(uv), -40.0), np.full(len(uv), H + 40.0)

    def row_time(y):  # rows past the first and last are read with them (lenssim.project's clip)
        return INTERVAL_MS * 1e-3 + np.clip(y, 0.0, H - 1.0) * delay + 0.5e-3

    def g(y):
        return project(X, row_time(y))[:, 1] - y

    for _ in range(60):  # bisection on the continuous row (g decreases: the image moves < 1 line per line)
        mid = 0.5 * (lo + hi)
        up = g(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    y = 0.5 * (lo + hi)
    expected = project(X, row_time(y)) - uv
    got = frame.aovs["flow_forward"].reshape(-1, 2).astype(np.float64)
    keep = inside(expected + uv)
    assert keep.mean() > 0.5
    assert np.abs(got[keep] - expected[keep]).max() <= 0.01
    # a global-shutter reading (every row at the reference time) would be pixels off
    t_global = np.full(len(uv), INTERVAL_MS * 1e-3 + 0.5 * (H - 1) * delay + 0.5e-3)
    assert np.abs(project(X, t_global) - uv - expected)[keep].max() > 0.5
    rolling = frame.truth["aovs"]["flow_forward"]["rolling"]
    assert rolling["steps"] <= 8 and rolling["last_step_px"] < 1e-6
    # lenssim.project through the next frame's own truth gives the same pixels
    nxt = lenssim.render(
        scene_of(camera(shutter=shutter, omega=OMEGA_DEG), [plane()], aovs=("position",)).with_overrides(
            [f"camera.shutter.open_ms={INTERVAL_MS}"]
        )
    )
    P = frame.aovs["flow_forward"]  # noqa: F841
    pos = plane_points(uv, t_row)
    again = lenssim.project(pos, nxt.truth) - uv
    assert np.abs(again[keep] - got[keep]).max() <= 1e-3


def test_flow_through_a_distorting_lens_matches_lenssim_project():
    """With OpenCV k1 = −0.3 (ray-space lens): each pixel's flow plus its centre is where
    lenssim.project puts its float32 position in the next frame's own truth (measured 1.1e-4 px,
    the float32 position's own rounding)."""
    lens = {"mode": "rays", "distortion": {"model": "opencv", "k1": -0.3}}
    frame = lenssim.render(scene_of(camera(), [plane()], aovs=("flow", "position"), lens=lens))
    nxt = lenssim.render(
        scene_of(camera(), [plane()], aovs=("position",), lens=lens).with_overrides(
            [f"camera.shutter.open_ms={INTERVAL_MS}"]
        )
    )
    P = frame.aovs["position"].reshape(-1, 3).astype(np.float64)
    expected = lenssim.project(P, nxt.truth) - pixels()
    got = frame.aovs["flow_forward"].reshape(-1, 2).astype(np.float64)
    keep = frame.aovs["occlusion_forward"].reshape(-1) == 0
    assert keep.mean() > 0.5
    assert np.abs(got[keep] - expected[keep]).max() <= 1e-3


def test_a_moving_object_carries_its_points_to_the_other_frame():
    """A still camera, a square moving at 1 m/s across the plane's front (global shutter): its
    pixels flow by fx·v·Δ/Z (2 px at Z = 1.2 m, Δ = 40 ms; measured 3.6e-7 px off), the plane's by 0; plane pixels it
    covers in the next frame are hidden (code 1)."""
    square = dict(occluder(), position=[0.0, 0.0, 1.2], velocity_m_s=[1.0, 0.0, 0.0])
    frame = lenssim.render(scene_of(camera(motion=False), [plane(), square], aovs=("flow", "instance")))
    inst = frame.aovs["instance"]
    flow = frame.aovs["flow_forward"].astype(np.float64)
    expected = R0_WC[0, 0] * K[0, 0] * 1.0 * INTERVAL_MS * 1e-3 / 1.2  # world +x is image −x here
    assert np.abs(flow[inst == 2][:, 0] - expected).max() <= 1e-3
    assert np.abs(flow[inst == 2][:, 1]).max() <= 1e-4
    assert np.abs(flow[inst == 1]).max() <= 1e-4
    hidden = frame.aovs["occlusion_forward"] == 1
    assert hidden.sum() > 5 and (inst[hidden] == 1).all()


def test_the_colour_image_does_not_change_when_flow_is_asked():
    with_flow = lenssim.render(scene_of(camera(), [plane(), occluder()]))
    without = lenssim.render(scene_of(camera(), [plane(), occluder()], aovs=()))
    assert np.array_equal(with_flow.image, without.image)
    assert without.aovs is None


SEQUENCE = """\
[render]
spp = 1
aovs = ["flow"]

[camera]
model = "pinhole"
resolution = [24, 16]
fx_px = 20.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]

[camera.shutter]
type = "global"
exposure_ms = 2.0

[camera.motion]
angular_velocity_deg_s = [0.0, 30.0, 0.0]

[[objects]]
type = "rectangle"
position = [0.0, 0.0, 3.0]
scale = 20.0
rotation_deg = [0.0, 180.0, 0.0]

[[lights]]
type = "constant"
"""


def test_a_sequence_writes_flow_layers_and_its_ends_have_no_neighbour(tmp_path):
    """``lenssim sequence`` at 10 fps, 3 frames: each EXR holds flow_forward.X/Y, flow_backward.X/Y
    (float) and occlusion_*.code (uint); the truth has the interval 1/fps; the first frame's
    backward flow is NaN with code 3 (its other frame null), the last frame's forward flow
    likewise; the middle frame has both, its centre moving by fx·tan(3°) (a 30°/s pan, 0.1 s)
    within 0.05 px, its previous frame the first (open_s 0)."""
    path = tmp_path / "seq.toml"
    path.write_text(SEQUENCE)
    out = tmp_path / "out"
    assert (
        main(["sequence", str(path), "--fps", "10", "--duration", "0.3", "-o", str(out), "--format", "none", "--quiet"])
        == 0
    )
    frames = []
    for k in range(3):
        channels, _ = read_exr(out / f"seq_{k:05d}.exr")
        truth = json.loads((out / f"seq_{k:05d}.json").read_text())
        assert {"flow_forward.X", "flow_forward.Y", "flow_backward.X", "occlusion_forward.code"} <= set(channels)
        assert channels["occlusion_forward.code"].dtype == np.uint32
        assert truth["aovs"]["flow_forward"]["interval_s"] == pytest.approx(0.1)
        frames.append((channels, truth))
    first, last = frames[0][0], frames[-1][0]
    assert np.isnan(first["flow_backward.X"]).all() and (first["occlusion_backward.code"] == 3).all()
    assert np.isnan(last["flow_forward.X"]).all() and (last["occlusion_forward.code"] == 3).all()
    assert frames[0][1]["aovs"]["flow_backward"]["other_frame"] is None
    mid = frames[1][0]
    assert np.isfinite(mid["flow_forward.X"]).all() and np.isfinite(mid["flow_backward.X"]).all()
    # a pan of 3° about the vertical: the centre column moves by fx·tan(3°) to the left
    centre = mid["flow_forward.X"][8, 12]
    assert abs(centre) == pytest.approx(20.0 * np.tan(np.radians(3.0)), abs=0.05)
    assert frames[1][1]["aovs"]["flow_backward"]["other_frame"]["open_s"] == pytest.approx(0.0, abs=1e-12)


def test_flow_on_a_still_frame_is_one_line_naming_the_key(tmp_path, capsys):
    still = SEQUENCE.replace("[camera.motion]\nangular_velocity_deg_s = [0.0, 30.0, 0.0]\n", "")
    path = tmp_path / "still.toml"
    path.write_text(still)
    assert main(["render", str(path), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "render.aovs" in err[0] and "flow" in err[0]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    # moving objects under a rolling shutter: no longer refused (each row sees them at its time)
    rolling = still.replace('type = "global"', 'type = "rolling"\nline_delay_us = 10.0').replace(
        'type = "rectangle"', 'type = "rectangle"\nvelocity_m_s = [0.1, 0.0, 0.0]'
    )
    path.write_text(rolling)
    assert main(["render", str(path), "-o", str(tmp_path / "r"), "--quiet"]) == 0
    truth = json.loads(next((tmp_path / "r").glob("*.json")).read_text())
    assert truth["aovs"]["flow_forward"]["rolling"]["last_step_px"] < 1e-6
    capsys.readouterr()
    # a bad interval
    path.write_text(SEQUENCE.replace("[render]\n", "[render]\nflow_interval_ms = -1.0\n"))
    assert main(["render", str(path), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "render.flow_interval_ms" in err[0]


# -- the device path (an ideal camera on a JIT variant) against the numpy float64 path ---------
def host_flow(scene, frame, velocities=None):
    """The frame's flow through the numpy path: the renderer's float64 ``ray_point`` plane (moving
    objects at the frame's reference time) and :func:`lenssim.frame.flow.frame_flow` on it."""
    from lenssim.frame import flow
    from lenssim.rendering.renderer import Renderer

    renderer = Renderer(scene)
    cam = scene.camera
    with flow.objects_at(renderer, scene, flow.reference_pose(cam)[0] if velocities is not None else None):
        chief, poses = flow.chief_camera(cam), flow.chief_pixel_poses(cam)
        points = renderer.chief_ray_planes(chief, None, ("ray_point",), None, poses)["ray_point"]
    return flow.frame_flow(scene, renderer, cam, frame.truth, points, velocities)


SHUTTERS = {
    "rolling": {"type": "rolling", "exposure_ms": 1.0, "line_delay_us": 500.0},
    "global": {"type": "global", "exposure_ms": EXPOSURE_MS},
}


@pytest.mark.parametrize("kind", sorted(SHUTTERS))
def test_the_device_flow_is_the_numpy_float64_flow(kind):
    """An ideal camera on llvm keeps its flow on Dr.Jit (lenssim.frame.flow.on_device): tilting,
    panning and dollying over the plane behind the square, its flow is the numpy float64 path's
    within 1e-6 px (measured 0: the same float32 values), its codes (visible, hidden, leaving) are
    the same pixel for pixel, and so are the rolling fixed point's steps."""
    from lenssim.frame import flow

    scene = scene_of(camera(shutter=SHUTTERS[kind]), [plane(), occluder()])
    frame = lenssim.render(scene)
    assert flow.on_device(frame_renderer(scene), scene.camera, None, None)
    planes, entries = host_flow(scene, frame)
    seen: set[int] = set()
    for name in ("forward", "backward"):
        got, expected = frame.aovs[f"flow_{name}"], planes[f"flow_{name}"]
        assert np.array_equal(np.isnan(got), np.isnan(expected))
        assert np.nanmax(np.abs(got.astype(np.float64) - expected)) <= 1e-6
        codes = frame.aovs[f"occlusion_{name}"]
        assert np.array_equal(codes, planes[f"occlusion_{name}"])
        seen |= {int(c) for c in np.unique(codes)}
        rolling = frame.truth["aovs"][f"flow_{name}"].get("rolling")
        assert (rolling is None) == (kind == "global")
        if rolling is not None:
            assert rolling["steps"] == entries[f"flow_{name}"]["rolling"]["steps"] >= 2
    assert {0, 1, 2} <= seen


def test_the_device_flow_of_a_moving_object_is_the_numpy_flow():
    """The moving square of the test above it, on the device and through the numpy path (its
    velocities from the instance plane): the same flow within 1e-6 px (measured 1.4e-14 px, on the
    still plane's flow of ~0) and the same codes."""
    square = dict(occluder(), position=[0.0, 0.0, 1.2], velocity_m_s=[1.0, 0.0, 0.0])
    scene = scene_of(camera(motion=False), [plane(), square], aovs=("flow", "instance"))
    frame = lenssim.render(scene)
    velocities = np.where((frame.aovs["instance"] == 2)[..., None], [1.0, 0.0, 0.0], 0.0)
    planes, _ = host_flow(scene, frame, velocities)
    for name in ("forward", "backward"):
        got = frame.aovs[f"flow_{name}"].astype(np.float64)
        assert np.nanmax(np.abs(got - planes[f"flow_{name}"])) <= 1e-6
        assert np.array_equal(frame.aovs[f"occlusion_{name}"], planes[f"occlusion_{name}"])
    assert (frame.aovs["occlusion_forward"] == 1).sum() > 5


def frame_renderer(scene):
    from lenssim.rendering.renderer import Renderer

    return Renderer(scene)


@pytest.mark.parametrize("kind", sorted(SHUTTERS))
def test_the_next_frame_compiles_no_flow_kernel(kind):
    """Times, poses and K enter the flow's kernels as opaque values: the chief-ray points and both
    neighbours' flow of a frame 7 ms later launch the very kernels (Dr.Jit's hashes of their code)
    of the frame before (with them as literals, dr.opaque patched away, they differ: checked)."""
    import drjit as dr

    from lenssim.frame import flow

    still = scene_of(camera(shutter=SHUTTERS[kind], omega=np.array([40.0, 60.0, 0.0])), [plane(), occluder()])
    still = still.with_overrides(["render.aovs=[]"])
    renderer = frame_renderer(still)

    def kernels(open_ms):
        frame = lenssim.render(still.with_overrides([f"camera.shutter.open_ms={open_ms}"]), renderer=renderer)
        scene = still.with_overrides([f"camera.shutter.open_ms={open_ms}", 'render.aovs=["flow"]'])
        dr.kernel_history()  # cleared
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            flow.frame_flow(scene, renderer, scene.camera, frame.truth, flow.device_points(renderer, scene.camera))
            return [k["hash"] for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)

    first = kernels(0.0)
    assert len(first) >= 3 and kernels(7.0) == first


# -- moving objects under a rolling shutter (each row sees them at its own time) ---------------
ROLL_DELAY = 1000e-6  # s per line: 47 ms readout, top to bottom
ROLL_SHUTTER = {"type": "rolling", "exposure_ms": 1.0, "line_delay_us": ROLL_DELAY * 1e6}
RECT_Z, RECT_HALF = 1.2, 0.3


def row_time(v, open_ms=0.0):
    """Shutter.line_mid_s of row v (top to bottom): open + v·delay + exposure/2."""
    return open_ms * 1e-3 + np.asarray(v, np.float64) * ROLL_DELAY + 0.5e-3


def moving_rectangle_frame(velocity, aovs=("flow", "instance", "position")):
    """A still camera, a rolling shutter, the plane at Z_PLANE and a fronto-parallel square of
    half-size RECT_HALF at z = RECT_Z moving at ``velocity`` (position at t = 0: the axis)."""
    square = dict(occluder(), position=[0.0, 0.0, RECT_Z], scale=RECT_HALF, velocity_m_s=list(velocity))
    return lenssim.render(scene_of(camera(shutter=ROLL_SHUTTER, motion=False), [plane(), square], aovs=aovs))


def test_a_horizontally_moving_rectangle_under_a_rolling_shutter_flows_by_fx_v_dt_over_z():
    """A square at z = 1.2 m moving sideways at 1 m/s, a still camera, a top-to-bottom rolling
    shutter (1 ms per line): its points stay on their row, so each neighbour's row is read Δ later
    (earlier) and the flow is exactly ∓fx·v·Δ/z (2 px; measured 3.6e-7 px off: the float32 hit's
    depth along the ray, 1.4e-7 relative, and the float32 flow), 0 vertically (measured 4e-15 px);
    the still plane's flow is 0 (1.4e-14 px)."""
    frame = moving_rectangle_frame([1.0, 0.0, 0.0])
    inst = frame.aovs["instance"]
    on_square = inst == 2
    assert on_square.sum() > 300
    expected = R0_WC[0, 0] * K[0, 0] * 1.0 * INTERVAL_MS * 1e-3 / RECT_Z  # world +x is image −x
    for name, sign in (("forward", 1.0), ("backward", -1.0)):
        flow = frame.aovs[f"flow_{name}"].astype(np.float64)
        assert np.abs(flow[on_square][:, 0] - sign * expected).max() <= 1e-6
        assert np.abs(flow[on_square][:, 1]).max() <= 1e-6
        assert np.abs(flow[inst == 1]).max() <= 1e-6
        rolling = frame.truth["aovs"][f"flow_{name}"]["rolling"]
        assert rolling["steps"] <= 3 and rolling["last_step_px"] < 1e-6
    # the square's points lie on it (z = 1.2) and the plane's on the plane
    position = frame.aovs["position"].astype(np.float64)
    assert np.abs(position[on_square][:, 2] - RECT_Z).max() <= 1e-5
    assert np.abs(position[inst == 1][:, 2] - Z_PLANE).max() <= 1e-5


def test_a_vertically_moving_rectangle_takes_the_rolling_fixed_point():
    """The square moving up at 3 m/s: its image moves at a = −fy·v_y/z = −150 px/s (world y up is
    image −y), and the row p' lands on is read (Δy)·delay later than the pixel's own row + Δ, so
    Δy = a·(Δ + Δy·delay): Δy = a·Δ/(1 − a·delay) = −5.2174 px forward (against −6 px if the row
    time were ignored) and +5.2174 px backward (Δy = a·(−Δ + Δy·delay)); measured 7.7e-7 px off
    (the float32 hit's depth, 1.4e-7 relative of 5.2 px, and the fixed point's last step below
    1e-6 px times its contraction a·delay = 0.15); 9 steps."""
    frame = moving_rectangle_frame([0.0, 3.0, 0.0])
    on_square = frame.aovs["instance"] == 2
    a = R0_WC[1, 1] * K[1, 1] * 3.0 / RECT_Z  # px/s
    dt = INTERVAL_MS * 1e-3
    for name, sign in (("forward", 1.0), ("backward", -1.0)):
        expected = sign * a * dt / (1.0 - a * ROLL_DELAY)
        flow = frame.aovs[f"flow_{name}"].astype(np.float64)
        assert np.abs(flow[on_square][:, 1] - expected).max() <= 3e-6, name
        assert np.abs(flow[on_square][:, 0]).max() <= 1e-6
        assert abs(expected - sign * a * dt) > 0.7  # the row time matters
        rolling = frame.truth["aovs"][f"flow_{name}"]["rolling"]
        assert 3 <= rolling["steps"] <= 12 and rolling["last_step_px"] < 1e-6


def test_a_rows_pixels_see_the_moving_rectangle_where_it_is_at_that_rows_time():
    """The rolling-shutter skew: the square moving sideways at 1 m/s covers, in row v, the pixels
    whose rays meet it where it is at the row's time (its edges at x = ±0.3 m + v·t(v): 2.35 px of
    slant from the top row to the bottom), so the instance plane is the analytic one pixel for
    pixel (the nearest pixel centre is 0.025 px from an edge) and differs from a reading at the
    frame's reference time in 20 pixels; the positions are where each ray meets the square or the
    plane within 1e-5 m (measured 1.7e-7 m on the square, 4.8e-6 m on the 40 m plane: float32)."""
    speed = 1.0
    frame = moving_rectangle_frame([speed, 0.0, 0.0])
    uv = pixels()
    t = row_time(uv[:, 1])
    # the ray of pixel (u, v) from the still camera (world x = −camera x, y = −camera y)
    x_at = lambda z: -(uv[:, 0] - K[0, 2]) / K[0, 0] * z  # noqa: E731
    y_at = lambda z: -(uv[:, 1] - K[1, 2]) / K[1, 1] * z  # noqa: E731
    off_x = np.abs(x_at(RECT_Z) - speed * t) - RECT_HALF
    off_y = np.abs(y_at(RECT_Z)) - RECT_HALF
    on_square = (off_x < 0) & (off_y < 0)
    margin = np.minimum(np.abs(off_x), np.abs(off_y)) * K[0, 0] / RECT_Z  # px to the nearest edge
    near_edge = margin < 1e-6
    got = frame.aovs["instance"].reshape(-1)
    assert not near_edge.any()
    assert np.array_equal(got, np.where(on_square, 2, 1))
    t_ref = row_time(0.5 * (H - 1))
    at_reference = (np.abs(x_at(RECT_Z) - speed * t_ref) < RECT_HALF) & (off_y < 0)
    assert (at_reference != on_square).sum() >= 20  # the slant: rows away from the middle differ
    z = np.where(on_square, RECT_Z, Z_PLANE)
    expected = np.stack([x_at(z), y_at(z), z], -1)
    position = frame.aovs["position"].reshape(-1, 3).astype(np.float64)
    assert np.abs(position - expected).max() <= 1e-5
    # the flow follows the surface it hit: the square's pixels move, the plane's do not
    flow = frame.aovs["flow_forward"].reshape(-1, 2).astype(np.float64)
    assert np.abs(flow[on_square, 0] + K[0, 0] * speed * INTERVAL_MS * 1e-3 / RECT_Z).max() <= 1e-6
    assert np.abs(flow[~on_square]).max() <= 1e-6


OCC_Z, OCC_HALF, OCC_X0, OCC_SPEED = 1.5, (0.35, 0.5), -0.1, 4.0


@pytest.mark.parametrize("device", [True, False], ids=["device", "numpy"])
def test_a_moving_occluder_hides_the_plane_where_it_is_when_that_row_is_read(device):
    """A still camera under the rolling shutter, the still plane behind a 0.7 × 1 m rectangle at
    z = 1.5 m moving sideways at 4 m/s (its image: 160 px/s, so 3.8 px between the top row's time
    and the frame's reference time): a plane pixel is hidden in the other frame (code 1) exactly
    when the segment from the camera to its point crosses the rectangle where it is at the time
    of the row p' lands on (the pixel's own row: nothing else moves), t ± Δ; pixels the rectangle
    covers only at that row time are code 1, and those it covers only at the other frame's
    reference time are code 0 (27–36 pixels of each kind). Pixel for pixel, on the device and
    through the numpy path (a disagreement allowed only within 1e-6 m of an edge: the nearest
    segment passes 5e-4 m from one)."""
    from lenssim.frame import flow as flow_module

    box = dict(
        occluder(),
        position=[OCC_X0, 0.0, OCC_Z],
        scale=[OCC_HALF[0], OCC_HALF[1], 1.0],
        velocity_m_s=[OCC_SPEED, 0.0, 0.0],
    )
    scene = scene_of(camera(shutter=ROLL_SHUTTER, motion=False), [plane(), box], aovs=("flow", "instance"))
    frame = lenssim.render(scene)
    if device:
        assert flow_module.on_device(frame_renderer(scene), scene.camera, None, None)
        codes_of = {name: frame.aovs[f"occlusion_{name}"] for name in ("forward", "backward")}
    else:  # the numpy path on the same scene: points traced at each pixel's time
        from lenssim.rendering.renderer import Renderer

        renderer = Renderer(scene)
        parts = flow_module.moving_parts(renderer, scene, scene.camera)
        motion = flow_module.chief_motion(parts, scene.camera)
        points = renderer.chief_ray_planes(scene.camera, None, ("ray_point",), motion=motion)["ray_point"]
        velocities = np.where((frame.aovs["instance"] == 2)[..., None], [OCC_SPEED, 0.0, 0.0], 0.0)
        planes, _ = flow_module.frame_flow(scene, renderer, scene.camera, frame.truth, points, velocities, parts)
        codes_of = {name: planes[f"occlusion_{name}"] for name in ("forward", "backward")}
        for name in ("forward", "backward"):
            got = frame.aovs[f"flow_{name}"].astype(np.float64)
            assert np.nanmax(np.abs(got - planes[f"flow_{name}"])) <= 1e-6
    uv = pixels()
    on_plane = frame.aovs["instance"].reshape(-1) == 1
    X = np.stack(
        [
            -(uv[:, 0] - K[0, 2]) / K[0, 0] * Z_PLANE,
            -(uv[:, 1] - K[1, 2]) / K[1, 1] * Z_PLANE,
            np.full(len(uv), Z_PLANE),
        ],
        -1,
    )
    Y = X * (OCC_Z / Z_PLANE)  # where the segment from the camera centre (the origin) crosses z = OCC_Z

    def covered(t):
        off = np.maximum(np.abs(Y[:, 0] - (OCC_X0 + OCC_SPEED * t)) - OCC_HALF[0], np.abs(Y[:, 1]) - OCC_HALF[1])
        return off < 0, np.abs(off)

    t_row = row_time(uv[:, 1])
    t_ref = row_time(0.5 * (H - 1))
    for name, step in (("forward", 1), ("backward", -1)):
        dt = step * INTERVAL_MS * 1e-3
        hidden, margin = covered(t_row + dt)
        hidden_at_reference, _ = covered(np.full(len(uv), t_ref + dt))
        codes = codes_of[name].reshape(-1)
        ok = on_plane & (margin >= 1e-6)
        assert np.array_equal(codes[ok], np.where(hidden[ok], 1, 0)), name
        only_row = ok & hidden & ~hidden_at_reference
        only_reference = ok & ~hidden & hidden_at_reference
        assert only_row.sum() >= 10 and (codes[only_row] == 1).all()
        assert only_reference.sum() >= 10 and (codes[only_reference] == 0).all()


def test_a_moving_camera_and_a_moving_plane_under_a_rolling_shutter_solve_one_fixed_point(slow_turn):
    """The camera tilts and pans (40°, 60°/s) and dollies under the rolling shutter (500 µs per
    line) while the textured plane slides in its own plane at (0.8, −0.5, 0) m/s: a plane sliding
    in itself keeps its place, so each pixel's point is where its ray at its row's time meets
    z = Z_PLANE, and it moves on to P + v·(t' − t). The forward and backward flow equal the
    analytic fixed point (the row y whose pose and time give y back: bisection with exact poses)
    within 2e-5 px (measured 3.8e-6 px: the poses lerped between lines), and the numpy path (the
    float64 ray_point plane traced at each pixel's time) gives the device's flow within 1e-6 px and
    its steps."""
    from lenssim.frame import flow as flow_module
    from lenssim.rendering.renderer import Renderer

    delay = 500e-6
    shutter = {"type": "rolling", "exposure_ms": 1.0, "line_delay_us": delay * 1e6}
    slide = np.array([0.8, -0.5, 0.0])
    scene = scene_of(camera(shutter=shutter, omega=OMEGA_DEG), [plane(velocity_m_s=slide.tolist())])
    frame = lenssim.render(scene)
    uv = pixels()
    t_row = uv[:, 1] * delay + 0.5e-3
    X = plane_points(uv, t_row)
    renderer = Renderer(scene)
    cam = scene.camera
    parts = flow_module.moving_parts(renderer, scene, cam)
    made = renderer.chief_ray_planes(
        cam,
        None,
        ("ray_point",),
        None,
        flow_module.chief_pixel_poses(cam),
        motion=flow_module.chief_motion(parts, cam),
    )
    points = made["ray_point"]
    assert np.abs(points.reshape(-1, 3) - X).max() <= 1e-5
    velocities = np.broadcast_to(slide, points.shape).copy()
    planes, entries = flow_module.frame_flow(scene, renderer, cam, frame.truth, points, velocities, parts)
    for name, step in (("forward", 1), ("backward", -1)):
        t0 = step * INTERVAL_MS * 1e-3

        def row_time(y, t0=t0):  # rows past the first and last are read with them
            return t0 + np.clip(y, 0.0, H - 1.0) * delay + 0.5e-3

        def g(y, row_time=row_time):
            t = row_time(y)
            return project(X + slide * (t - t_row)[:, None], t)[:, 1] - y

        lo, hi = np.full(len(uv), -40.0), np.full(len(uv), H + 40.0)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            up = g(mid) > 0
            lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        y = 0.5 * (lo + hi)
        t = row_time(y)
        expected = project(X + slide * (t - t_row)[:, None], t) - uv
        got = frame.aovs[f"flow_{name}"].reshape(-1, 2).astype(np.float64)
        keep = inside(expected + uv)
        assert keep.mean() > 0.5
        assert np.abs(got[keep] - expected[keep]).max() <= 2e-5, name
        # the camera alone (the plane held still) would be pixels off
        still = project(X, t) - uv
        assert np.abs(still - expected)[keep].max() > 0.5
        host = planes[f"flow_{name}"]
        assert np.array_equal(np.isnan(host), np.isnan(frame.aovs[f"flow_{name}"]))
        assert np.nanmax(np.abs(host - frame.aovs[f"flow_{name}"])) <= 1e-6
        assert np.array_equal(planes[f"occlusion_{name}"], frame.aovs[f"occlusion_{name}"])
        rolling = frame.truth["aovs"][f"flow_{name}"]["rolling"]
        assert rolling["steps"] == entries[f"flow_{name}"]["rolling"]["steps"]
        assert rolling["steps"] <= 10 and rolling["last_step_px"] < 1e-6
