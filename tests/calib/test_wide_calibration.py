"""Wide-angle calibration (issue 24): ``lenssim calib verify`` fits a wide dataset in its own model
family — cv2.fisheye.calibrate (``fisheye``), cv2.omnidir.calibrate (``omni``, ``ucm``) and lenssim's
own least squares (:mod:`lenssim.calib.wide_calibrate`: every family) — and the pose sampler spreads
the boards over a wide lens's image circle (:func:`lenssim.calib.poses.sample_wide_poses`).

The rendered tests: 640×480, 16 spp, an 11×8 board of 30 mm squares, a 190° field (the image circle
at 0.95 of the half height; the Kannala–Brandt fisheye has no circle and fills the frame), fits on
the detected, saddle-refined corners only (``points="detected"``). Measured, lenssim's fit (OpenCV's
in brackets where it differs), relative errors:

    family         views (detected)  fx        fy        | coefficients asked for
    ucm            10 (9)            +0.010 %  +0.004 %  | xi +0.032 %          [cv2.omnidir the same]
    eucm           10 (9)            +0.039 %  +0.036 %  | alpha +0.045 %, beta -0.057 %
    fov            10 (9)            +0.054 %  +0.056 %  | w +0.024 %
    fisheye (KB)   10 (7)            +0.030 %  +0.035 %  | (k1..k4 not asked)   [cv2.fisheye +0.017 %, +0.050 %]
    double_sphere  16 (16)           +0.026 %  +0.028 %  | xi -0.001 %, alpha +0.006 %
    omni           16 (15)           -0.38 %   -0.39 %   | xi -0.82 %           [cv2.omnidir the same]

The double sphere's and the Mei model's (omni's) focal lengths are the exception to the issue's
0.1 %: their paraxial focal length is f/(1 + ξ), and f alone is only as good as ξ. Their Cramér–Rao
bounds for f (independent corner errors of 0.035 px, these poses) are 0.11 % (double sphere) and
1.1 % (omni) at 16 views, 0.067 % and 0.45 % at 30 views (0.03 px); the omni's is still 0.24 % with
exact poses and 1620 corners spread evenly over the whole image circle, and the fit's own ±1σ says
the same (1.0 % here). So the double sphere's f is asserted to 0.3 %, the omni's to 2 % and its ξ to
3 %; every other f to 0.1 % and ξ, α, β, w to 1 %.

The issue's full run, 30 views per family at 640×480 (64 spp, the same scenes):

    .venv/bin/python tests/calib/test_wide_calibration.py --full [--views 30] [--spp 64] [--out DIR]

measured (73 s on 2 cores; :data:`FULL_RUN_MEASURED`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lenssim.calib import poses
from lenssim.calib import wide_calibrate as wc
from lenssim.calib.targets import Target
from lenssim.camera.model import Camera
from lenssim.lens.distortion import Distortion, fisheye_project, pixels_from_rays
from lenssim.lens.wide import WIDE_MODELS
from lenssim.lens.xp import NP

cv2 = pytest.importorskip("cv2")

#: The truth of each family's dataset (realistic values: double sphere and EUCM as Usenko et al. 2018
#: list for 195° lenses, a Kalibr-like omni-radtan).
TRUTH = {
    "fisheye": {"k1": 0.03, "k2": -0.005, "k3": 0.001, "k4": -2e-4},
    "omni": {"xi": 0.9, "k1": -0.05, "k2": 0.01, "p1": 1e-3, "p2": -5e-4},
    "ucm": {"xi": 0.8},
    "double_sphere": {"xi": -0.2, "alpha": 0.6},
    "eucm": {"alpha": 0.6, "beta": 1.1},
    "fov": {"w": 0.9},
}
#: Views per family in the rendered tests (the two ill-conditioned focal lengths need more).
VIEWS = {"fisheye": 10, "omni": 16, "ucm": 10, "double_sphere": 16, "eucm": 10, "fov": 10}
#: Tolerances (relative): the focal lengths, and the coefficients that are asked for (ξ, α, β, w).
F_TOL = {"fisheye": 1e-3, "omni": 2e-2, "ucm": 1e-3, "double_sphere": 3e-3, "eucm": 1e-3, "fov": 1e-3}
C_TOL = {"omni": 3e-2}
ASKED = {"xi", "alpha", "beta", "w"}


def coeffs_of(family: str) -> tuple[float, ...]:
    return tuple(float(TRUTH[family][k]) for k in wc.model(family).params)


def focal_for(family: str, height: int, field_deg: float = 190.0, fill: float = 0.95) -> float:
    """The focal length that puts the field's edge at ``fill`` of the half height."""
    th = math.radians(field_deg / 2)
    m = wc.project_jac(family, np.array([[math.sin(th), 0.0, math.cos(th)]]), coeffs_of(family))[0][0, 0]
    return fill * (height / 2) / m


def wide_scene(family, width=640, height=480, spp=16, views=10, seed=0, cols=11, rows=8, field_deg=190.0) -> str:
    """A calibration file for ``family`` (mode = "rays"; ``field_deg`` the image circle for the wide
    models, the fold check's field for the fisheye)."""
    f = focal_for(family, height, field_deg)
    keys = "\n".join(f"{k} = {v!r}" for k, v in TRUTH[family].items())
    return f"""description = "wide-angle calibration test: {family}"
[render]
spp = {spp}
seed = 1
max_depth = 2
[camera]
model = "pinhole"
resolution = [{width}, {height}]
fx_px = {f:.4f}
fy_px = {f * 1.004:.4f}
principal_point_px = [{width / 2 + 0.8:.3f}, {height / 2 - 1.4:.3f}]
position = [0.0, 0.0, -0.8]
look_at = [0.0, 0.0, 0.0]
[lens]
mode = "rays"
[lens.distortion]
model = "{family}"
{keys}
field_deg = {field_deg}
[[lights]]
type = "constant"
radiance = 1.0
[calib]
views = {views}
seed = {seed}
[calib.target]
type = "checkerboard"
cols = {cols}
rows = {rows}
square_mm = 30.0
"""


def make(folder: Path, family: str, **kw) -> dict:
    from lenssim.calib import dataset

    folder.parent.mkdir(parents=True, exist_ok=True)
    path = folder.with_suffix(".toml")
    path.write_text(wide_scene(family, **kw))
    with open(os.devnull, "w") as quiet:
        return dataset.build(path, folder, stream=quiet, exr=False)


def rows_of(fit: dict) -> dict:
    return {row["param"]: row for row in fit["table"]}


# -- the projections and their derivatives ---------------------------------------------------------------
def _rays(n=300, seed=0, max_deg=100.0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, math.radians(max_deg), n)
    ph = rng.uniform(0, 2 * math.pi, n)
    X = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1) * rng.uniform(0.3, 3, n)[:, None]
    X[0] = [0.0, 0.0, 1.3]  # on the axis
    return X


SAMPLE_COEFFS = {
    **{f: coeffs_of(f) for f in TRUTH},
    "equidistant": (),
    "equisolid": (),
    "stereographic": (),
    "orthographic_fisheye": (),
}


@pytest.mark.parametrize("name", list(wc.MODELS))
def test_projections_are_lenssims(name):
    """wide_calibrate's projections (written again with their derivatives) are lenssim's own, past 90°."""
    X = _rays(max_deg=85.0 if name == "orthographic_fisheye" else 100.0)
    c = SAMPLE_COEFFS[name]
    m = wc.project_jac(name, X, c)[0]
    if name == "fisheye":
        ref = np.stack(fisheye_project(X[:, 0], X[:, 1], X[:, 2], c, NP), -1)
    else:
        mx, my, _ = WIDE_MODELS[name].project(X[:, 0], X[:, 1], X[:, 2], c, NP)
        ref = np.stack([mx, my], -1)
    assert np.abs(m - ref).max() < 1e-12 * (1 + np.abs(ref).max())


@pytest.mark.parametrize("name", list(wc.MODELS))
def test_analytic_jacobians_match_finite_differences(name):
    """d(mx, my)/d(x, y, z) and d(mx, my)/d(coefficients), analytic, vs central differences (h = 1e-6):
    measured at most 1.9e-10 relative to the largest entry (every model, rays to 100° and on the axis)."""
    X = _rays(max_deg=85.0 if name == "orthographic_fisheye" else 100.0)
    c = SAMPLE_COEFFS[name]
    _, dX, dc = wc.project_jac(name, X, c)
    h = 1e-6
    fdX = np.stack(
        [(wc.project_jac(name, X + h * e, c)[0] - wc.project_jac(name, X - h * e, c)[0]) / (2 * h) for e in np.eye(3)],
        -1,
    )
    assert np.abs(dX - fdX).max() <= 1e-8 * np.abs(fdX).max()
    for k in range(len(c)):
        cp, cm = list(c), list(c)
        cp[k] += h
        cm[k] -= h
        fd = (wc.project_jac(name, X, cp)[0] - wc.project_jac(name, X, cm)[0]) / (2 * h)
        assert np.abs(dc[:, :, k] - fd).max() <= 1e-8 * max(np.abs(fd).max(), 1e-12), (name, k)


@pytest.mark.parametrize("name", ["double_sphere", "omni", "fov"])
def test_residual_jacobian_with_the_poses_matches_finite_differences(name):
    """The whole Jacobian (intrinsics, coefficients, each view's rvec through cv2.Rodrigues's own
    derivative, tvec) vs central differences of the residuals."""
    rng = np.random.default_rng(2)
    obj = Target("checkerboard", 5, 4, 0.04).object_points()
    c = SAMPLE_COEFFS[name]
    x = [300.0, 302.0, 321.0, 238.0, *c]
    for _ in range(3):
        x += [*rng.uniform(-0.6, 0.6, 3), *rng.uniform(-0.1, 0.1, 2), rng.uniform(0.2, 0.4)]
    x = np.asarray(x)
    imgs = [np.zeros((len(obj), 2))] * 3
    _, J = wc.residuals_and_jacobian(name, x, [obj] * 3, imgs)
    fd = np.empty_like(J)
    for k in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd[:, k] = (
            wc.residuals_and_jacobian(name, xp, [obj] * 3, imgs, False)[0]
            - wc.residuals_and_jacobian(name, xm, [obj] * 3, imgs, False)[0]
        ) / (2 * h)
    assert np.abs(J - fd).max() <= 1e-6 * np.abs(fd).max()


def _synthetic(name, views=12, seed=1, noise=0.0):
    """Exact (or noisy) pixels of a 9×6 board seen by ``name`` at 640×480, boards up to 80° off the axis."""
    rng = np.random.default_rng(seed)
    obj = Target("checkerboard", 9, 6, 0.03).object_points()
    c = SAMPLE_COEFFS[name]
    f = focal_for(name, 480, 190.0) if name in TRUTH else 150.0
    intr = (f, f * 1.003, 321.3, 238.7)
    objs, imgs = [], []
    max_deg = 45.0 if name == "orthographic_fisheye" else 80.0  # that one sees only to 90°
    for _ in range(views):
        th, ph = math.radians(rng.uniform(0, max_deg)), rng.uniform(0, 2 * math.pi)
        d = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
        R = wc._rotation_to_z(d).T @ cv2.Rodrigues(rng.uniform(-0.5, 0.5, 3))[0]
        t = rng.uniform(0.15, 0.4) * d - R @ np.array([0.12, 0.075, 0.0])
        objs.append(obj)
        imgs.append(wc.pixels(name, obj @ R.T + t, intr, c) + rng.normal(0, noise, (len(obj), 2)))
    return objs, imgs, intr, c


@pytest.mark.parametrize("name", list(wc.MODELS))
def test_exact_points_are_recovered_from_a_start_without_the_truth(name):
    """From the field search's start (nothing of the truth) the least squares ends at the truth
    (exact points: measured 1e-14 relative; the double sphere needs its second start, see calibrate)."""
    objs, imgs, intr, c = _synthetic(name)
    fit = wc.calibrate(name, objs, imgs, (640, 480))
    assert fit.rms_px < 1e-6
    assert np.allclose(fit.intrinsics, intr, rtol=1e-7, atol=1e-6)
    assert np.allclose(fit.coeffs, c, rtol=1e-6, atol=1e-8)
    assert fit.initial["coeffs"] == list(wc.model(name).neutral)


def test_outlier_rejection_leaves_out_a_misplaced_corner():
    objs, imgs, intr, c = _synthetic("eucm", views=8, noise=0.03)
    imgs[2] = imgs[2].copy()
    imgs[2][5] += [2.0, -1.0]
    fit = wc.calibrate("eucm", objs, imgs, (640, 480))
    assert fit.rejected == 1 and not fit.inliers[2][5]
    assert abs(fit.intrinsics[0] / intr[0] - 1) < 5e-4 and fit.rms_px < 0.05
    assert len(fit.std) == 6 and all(s > 0 for s in fit.std)


# -- pose sampling over a wide lens's field ---------------------------------------------------------------
def _camera(K, W=640, H=480):
    return Camera("pinhole", W, H, np.asarray(K, np.float64), np.eye(3), np.zeros(3))


def _wide_projector(family, W=640, H=480):
    f = focal_for(family, H)
    K = np.array([[f, 0, W / 2 + 0.8], [0, f * 1.004, H / 2 - 1.4], [0, 0, 1]])
    dist = Distortion(family, coeffs_of(family), 190.0)
    return _camera(K, W, H), (lambda j, pc: pixels_from_rays(pc, K, (W, H), dist))


def test_which_projections_are_wide():
    K = np.array([[550.0, 0, 320], [0, 548, 240], [0, 0, 1]])
    cam = _camera(K)
    for model, c in (("none", ()), ("opencv", (-0.12, 0.03) + (0.0,) * 10), ("poly3", (0.02,))):
        dist = Distortion(model, c)
        assert not poses.is_wide_projection(cam, lambda pc, d=dist: pixels_from_rays(pc, K, (640, 480), d))
    assert not poses.is_wide_projection(cam, lambda pc: (pc @ K.T)[:, :2] / (pc @ K.T)[:, 2:3])
    kb = Distortion("fisheye", coeffs_of("fisheye"))
    assert poses.is_wide_projection(cam, lambda pc: pixels_from_rays(pc, K, (640, 480), kb))
    for family in ("double_sphere", "ucm", "fov"):
        cam_w, project = _wide_projector(family)
        assert poses.is_wide_projection(cam_w, lambda pc, p=project: p(0, pc))
    # a wide model narrowed to a 120° cone (no ray past 90°): its cone, inside the frame, tells it apart;
    # at a focal length that puts the whole frame inside the cone it is a pinhole-like lens there
    narrow = Distortion("eucm", coeffs_of("eucm"), 120.0)
    K150 = np.array([[150.0, 0, 320], [0, 150, 240], [0, 0, 1]])
    assert poses.is_wide_projection(_camera(K150), lambda pc: pixels_from_rays(pc, K150, (640, 480), narrow))
    assert not poses.is_wide_projection(cam, lambda pc: pixels_from_rays(pc, K, (640, 480), narrow))


#: sha256[:16] of every view's R and t bytes, sampled before the wide mode existed (git 4c82487):
#: the ordinary lenses' poses are the same, draw for draw.
ORDINARY_DIGESTS = {
    ("none", 12): "63ea585f2093cd16",
    ("none", 10): "0000291b273e034a",
    ("opencv", 12): "9cbb16fded38019b",
    ("opencv", 10): "1db567b97d184e5b",
    ("poly3", 12): "5fef30aeb5e7da1a",
    ("poly3", 10): "4af553e832eba182",
}


@pytest.mark.parametrize("model,views", list(ORDINARY_DIGESTS))
def test_ordinary_lenses_sample_the_same_poses_as_before(model, views):
    K = np.array([[550.0, 0, 320], [0, 548, 240], [0, 0, 1]])
    dist = Distortion(model, {"none": (), "opencv": (-0.12, 0.03) + (0.0,) * 10, "poly3": (0.02,)}[model])
    opts = poses.PoseOptions(views=12, seed=3) if views == 12 else poses.PoseOptions(10, 1, partial_fraction=0.3)
    out = poses.sample_poses(
        Target("checkerboard", 9, 6, 0.03),
        [(_camera(K), np.eye(3), np.zeros(3))],
        lambda j, pc: pixels_from_rays(pc, K, (640, 480), dist),
        opts,
    )
    h = hashlib.sha256()
    for p in out:
        h.update(np.asarray(p["R"], np.float64).tobytes())
        h.update(np.asarray(p["t"], np.float64).tobytes())
    assert h.hexdigest()[:16] == ORDINARY_DIGESTS[(model, views)]


@pytest.mark.parametrize("family", ["double_sphere", "fisheye", "eucm"])
def test_wide_poses_reach_the_image_circles_edge_all_around(family):
    """16 views of an 11×8 board: the corners reach beyond 80 % of the field's edge radius (the image
    circle, or the frame where it cuts the circle) in every one of 8 azimuth sectors, at most 100 % of
    it, every corner inside the frame with the margin and seen by the lens. Measured per sector:
    0.82..0.93 (double sphere), 0.87..1.00 (fisheye: the frame is its edge), 0.84..0.92 (eucm)."""
    cam, project = _wide_projector(family)
    field = poses.lens_field(cam, lambda pc: project(0, pc))
    assert field is not None
    target = Target("checkerboard", 11, 8, 0.03)
    sampled = poses.sample_poses(target, [(cam, np.eye(3), np.zeros(3))], project, poses.PoseOptions(views=16))
    obj = target.object_points()
    uv = np.concatenate([project(0, obj @ p["R"].T + p["t"]) for p in sampled])
    assert np.isfinite(uv).all()
    assert uv.min() >= 19.5 and uv[:, 0].max() <= 640 - 20.5 and uv[:, 1].max() <= 480 - 20.5
    frac = field.image_radius(uv)
    d = uv - field.pp
    sector = ((np.arctan2(d[:, 1], d[:, 0]) + math.pi) / (2 * math.pi) * 8).astype(int) % 8
    reach = [frac[sector == s].max() for s in range(8)]
    assert min(reach) > 0.8 and max(reach) <= 1.0 + 1e-9, reach
    # and the boards are spread over the circle: every sector holds corners of at least two views
    per_view = [np.unique(sector[k * len(obj) : (k + 1) * len(obj)]) for k in range(len(sampled))]
    assert all(sum(s in v for v in per_view) >= 2 for s in range(8))


def test_wide_partial_views_cross_the_edge():
    cam, project = _wide_projector("double_sphere")
    target = Target("checkerboard", 9, 6, 0.03)
    opts = poses.PoseOptions(views=10, seed=2, partial_fraction=0.3)
    sampled = poses.sample_poses(target, [(cam, np.eye(3), np.zeros(3))], project, opts)
    obj, flat = target.object_points(), target.flat_points()
    normals = target.surface_normal(flat[:, 0], flat[:, 1])
    partial = [p for p in sampled if p["partial"]]
    assert len(partial) == 3
    for p in partial:
        pc = obj @ p["R"].T + p["t"]
        vis = poses.visible(project(0, pc), pc, normals @ p["R"].T, 640, 480, behind=True)
        assert 0.3 <= vis.mean() <= 0.9


# -- rendered datasets, verified -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """Each family's dataset, made once (see the module docstring for its settings)."""
    root = tmp_path_factory.mktemp("wide")
    cache: dict[str, Path] = {}

    def get(family):
        if family not in cache:
            make(root / family, family, views=VIEWS[family])
            cache[family] = root / family
        return cache[family]

    return get


@pytest.mark.parametrize("family", list(TRUTH))
def test_verify_recovers_each_family_from_its_detected_corners(datasets, family):
    """The module docstring lists what each family measures; f to 0.1 % and ξ, α, β, w to 1 % but
    for the double sphere's and the omni's f (and the omni's ξ): their bounds are said there."""
    from lenssim.calib import verify

    rep = verify.verify(datasets(family), points="detected")
    print(verify.format_report(rep))
    (r,) = rep["cameras"]
    assert r["family"] == family and r["views_truth_points"] == 0
    assert r["views_detected"] >= VIEWS[family] - 3 and r["detection_mean_px"] < 0.06
    methods = [f["method"] for f in r["fits"]]
    assert methods == [m for m in (verify.OPENCV_WIDE.get(family), verify.LENSSIM_FIT) if m]
    for fit in r["fits"]:
        assert "error" not in fit, fit
        rows = rows_of(fit)
        assert fit["rms_px"] < 0.06, (fit["method"], fit["rms_px"])
        for p in ("fx", "fy"):
            assert abs(rows[p]["relative"]) < F_TOL[family], (fit["method"], p, rows[p]["relative"])
        for p in ASKED & set(rows):
            assert abs(rows[p]["relative"]) < C_TOL.get(family, 1e-2), (fit["method"], p, rows[p]["relative"])
        assert abs(rows["cx"]["error"]) < 0.3 and abs(rows["cy"]["error"]) < 0.3


def test_detected_corners_reach_the_image_circles_edge(datasets):
    """In the rendered double-sphere dataset the detector finds corners beyond 80 % of the circle's
    radius on both sides of the image (measured 0.93 left, 0.90 right)."""
    from lenssim.calib import verify

    folder = datasets("double_sphere")
    data = json.loads((folder / "dataset.json").read_text())
    cam = data["cameras"][0]
    f = wc.MODELS["double_sphere"]
    K = np.asarray(cam["K"])
    dist = Distortion(f.name, tuple(cam["distortion"]["dist_coeffs"]), 190.0)
    field = poses.lens_field(_camera(K), lambda pc: pixels_from_rays(pc, K, (640, 480), dist))
    assert field is not None
    found = []
    for v in cam["views"]:
        gray, linear = verify.view_images(folder, v, "png", linear=True)
        pts, _ = verify.detect(gray, data["target"], linear)
        if pts is not None:
            found.append(pts)
    uv = np.concatenate(found)
    frac = field.image_radius(uv)
    left, right = uv[:, 0] < field.pp[0], uv[:, 0] > field.pp[0]
    assert frac[left].max() > 0.8 and frac[right].max() > 0.8, (frac[left].max(), frac[right].max())


def test_verify_falls_back_to_the_truth_where_detection_fails(datasets, monkeypatch):
    """points="auto" (the wide default): a view without a detection takes the truth's visible points
    (those past 90° off the axis included) and the report says so; "detected" leaves it out."""
    from lenssim.calib import verify

    folder = datasets("eucm")
    real = verify.detect
    calls = {"n": 0}

    def flaky(gray, target, refine_image=None):
        calls["n"] += 1
        return (None, None) if calls["n"] == 1 else real(gray, target, refine_image)

    monkeypatch.setattr(verify, "detect", flaky)
    rep = verify.verify(folder)
    r = rep["cameras"][0]
    assert r["points_source"] == "auto" and r["views_truth_points"] >= 1
    assert r["per_view"][0]["points"] == "truth"
    text = verify.format_report(rep)
    assert "the truth's points in" in text and "(detection failed there)" in text
    truth = verify.verify(folder, points="truth")["cameras"][0]
    assert truth["views_detected"] == 0 and truth["detection_mean_px"] is None
    fit = rows_of(truth["fits"][-1])  # exact points: the truth, up to the optimizer
    assert abs(fit["fx"]["relative"]) < 1e-6 and abs(fit["alpha"]["relative"]) < 1e-6


def test_cli_verify_prints_and_writes_json_per_fit(datasets, capsys):
    from lenssim.cli import main
    from lenssim.commands.calib import WIDE_FIT_MODELS

    assert WIDE_FIT_MODELS == tuple(wc.MODELS)
    folder = datasets("ucm")
    assert main(["calib", "verify", str(folder)]) == 0
    text = capsys.readouterr().out
    assert "cv2.omnidir.calibrate (ucm" in text and "lenssim least squares (ucm" in text and "RMS" in text
    assert "xi" in text and "±1σ" in text
    assert main(["calib", "verify", str(folder), "--json", "--points", "truth"]) == 0
    rep = json.loads(capsys.readouterr().out)
    (r,) = rep["cameras"]
    assert r["points_source"] == "truth" and [f["method"] for f in r["fits"]] == [
        "cv2.omnidir.calibrate",
        "lenssim least squares",
    ]
    for fit in r["fits"]:
        assert fit["rms_px"] < 1e-4 and {row["param"] for row in fit["table"]} == {"fx", "fy", "cx", "cy", "xi"}
    # another family asked for: the eucm fitted to the ucm's points (no truth for its coefficients)
    assert main(["calib", "verify", str(folder), "--json", "--points", "truth", "--dist-model", "eucm"]) == 0
    (r,) = json.loads(capsys.readouterr().out)["cameras"]
    rows = rows_of(r["fits"][0])
    assert r["family"] == "eucm" and rows["alpha"]["truth"] is None and rows["fx"]["truth"] is not None


# -- the full run ---------------------------------------------------------------------------------------
#: Measured by ``--full`` (30 views, 640×480, 64 spp, 11×8 board, detected corners only; 73 s in all on
#: two cores): family, method (lenssim: its least squares), views detected, RMS, relative errors.
FULL_RUN_MEASURED = """
fisheye       cv2.fisheye.calibrate 19/30, RMS 0.0268 px | fx +0.0379%, fy +0.0355%
fisheye       lenssim               19/30, RMS 0.0279 px | fx +0.0354%, fy +0.0295%
omni          cv2.omnidir.calibrate 28/30, RMS 0.0310 px | fx +0.3720%, fy +0.3649%, xi +0.7228%
omni          lenssim               28/30, RMS 0.0310 px | fx +0.3720%, fy +0.3649%, xi +0.7228%
ucm           cv2.omnidir.calibrate 29/30, RMS 0.0320 px | fx +0.0165%, fy +0.0131%, xi +0.0004%
ucm           lenssim               29/30, RMS 0.0320 px | fx +0.0165%, fy +0.0131%, xi +0.0004%
double_sphere lenssim               26/30, RMS 0.0293 px | fx -0.0227%, fy -0.0180%, xi +0.1917%, alpha -0.0092%
eucm          lenssim               27/30, RMS 0.0295 px | fx +0.0304%, fy +0.0284%, alpha -0.0139%, beta +0.0688%
fov           lenssim               26/30, RMS 0.0295 px | fx +0.0287%, fy +0.0264%, w +0.0138%
"""


def full_run(out: Path, views: int = 30, spp: int = 64, width: int = 640) -> list[dict]:
    """Every family at ``views`` views, ``width`` × 3/4 width, ``spp``: dataset, verify (detected
    corners only), a table of each fit's errors."""
    from lenssim.calib import verify

    rows = []
    for family in TRUTH:
        t0 = time.perf_counter()
        folder = out / f"{family}_{views}"
        make(folder, family, views=views, spp=spp, width=width, height=width * 3 // 4)
        t1 = time.perf_counter()
        rep = verify.verify(folder, points="detected")
        t2 = time.perf_counter()
        r = rep["cameras"][0]
        for fit in r["fits"]:
            if "error" in fit:
                rows.append({"family": family, "method": fit["method"], "error": fit["error"]})
                continue
            rel = {row["param"]: row["relative"] for row in fit["table"] if row["relative"] is not None}
            rows.append(
                {
                    "family": family,
                    "method": fit["method"],
                    "views": f"{r['views_detected']}/{r['views']}",
                    "rms_px": fit["rms_px"],
                    "detection_mean_px": r["detection_mean_px"],
                    **rel,
                    "make_s": t1 - t0,
                    "verify_s": t2 - t1,
                }
            )
        print(verify.format_report(rep), flush=True)
    return rows


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="the issue's full wide-angle calibration run")
    ap.add_argument("--full", action="store_true", required=True)
    ap.add_argument("--views", type=int, default=30)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--out", default="renders/wide_calibration_full")
    a = ap.parse_args()
    result = full_run(Path(a.out), a.views, a.spp, a.width)
    for row in result:
        cells = [f"{k} {100 * v:+.4f}%" for k, v in row.items() if k in ("fx", "fy", *ASKED) and v is not None]
        print(
            f"{row['family']:14s} {row['method']:24s} "
            + (
                row["error"]
                if "error" in row
                else f"{row['views']} views, RMS {row['rms_px']:.4f} px | "
                + ", ".join(cells)
                + f" | make {row['make_s']:.0f} s, verify {row['verify_s']:.0f} s"
            ),
            file=sys.stdout,
        )
