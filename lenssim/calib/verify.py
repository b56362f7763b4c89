"""Verify a dataset with OpenCV: detect, compare with the truth, calibrate, DLT.

``verify(folder)`` detects the target in every image (checkerboard: ``findChessboardCornersSB``
with ``CALIB_CB_ACCURACY | CALIB_CB_EXHAUSTIVE`` — ``CALIB_CB_NORMALIZE_IMAGE`` made it miss
clearly visible tilted boards on these renders — its corners then refined (``refine="saddle"``, the
default) to the saddle points of the Gaussian-smoothed *linear* image (:mod:`lenssim.calib.saddle`:
the PNG decoded from sRGB, or the EXR's G plane; 0.007 px mean instead of SB's 0.023–0.03 px on
1280×960 views at 64 spp, benchmarks/bench_calib_samplers.py); circles: ``findCirclesGrid``; ChArUco:
``CharucoDetector``),
matches each detection to the true point (by id for ChArUco, nearest true point otherwise, so a
detector's reversed ordering does not matter), reports mean/max pixel error, runs
``cv2.calibrateCamera`` on the detections (and ``cv2.stereoCalibrate`` for rigs), and a DLT on
one view. OpenCV (``opencv-python-headless`` >= 4.7) is an optional extra, needed only here.

Calibration flags (``dist_model``): "auto" fits the truth's model family: k1, k2, p1, p2 (k3 fixed
at 0) when the truth's k3..k6 are zero, k1, k2, p1, p2, k3 when k3 is not, the rational model when
k4..k6 are not; p1, p2 are fixed at 0 when the truth's are 0 (otherwise they trade against cx, cy).

A dataset rendered through a lens system (camera.model = "lens") has no true coefficients, only
the lens's best OpenCV fit (its truth's ``lens.system.opencv_fit``: chief rays over the whole
field, K fixed). For it verify also calibrates with each OpenCV model — 5 coefficients (k1, k2,
p1, p2, k3), 8 (``CALIB_RATIONAL_MODEL``) and 14 (``| CALIB_THIN_PRISM_MODEL |
CALIB_TILTED_MODEL``) — and reports, per model, the calibration's RMS and K error next to the
truth fit's RMS and maximum residual: how well each model can follow that lens (``lens_system_models``).

A wide-angle dataset (the truth's model one of :data:`lenssim.calib.wide_calibrate.MODELS`, or
``dist_model`` naming one) is fitted in its own model family (:func:`verify_wide_camera`):
``fisheye`` (Kannala–Brandt) with ``cv2.fisheye.calibrate``, ``omni`` and ``ucm`` with
``cv2.omnidir.calibrate`` (the ucm with k1, k2, p1, p2 fixed at 0), and every family, those three
included, with lenssim's own least squares (:mod:`lenssim.calib.wide_calibrate`): truth vs
estimate per parameter and the RMS reprojection error of each fit. Its points (``points``):
"auto" (the default for wide datasets) takes the detections and, in a view where the detector
finds no target (a strongly distorted board), the truth's visible image points, and says so per
view; "detected" only the detections (the pinhole default, as before); "truth" only the truth's.
Its visibility counts the points past 90° off the axis that a wide lens sees
(:func:`lenssim.calib.poses.visible` with ``behind``). A rig of wide cameras gets no stereo check.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError, UserError
from lenssim.base.exr import read_exr
from lenssim.base.imagefile import read_with_opencv
from lenssim.base.srgb import srgb_decode
from lenssim.calib import dlt, poses
from lenssim.calib import wide_calibrate as wc
from lenssim.calib.saddle import refine_saddles
from lenssim.calib.targets import target_from_dict, target_from_truth


def _cv2():
    try:
        import cv2
    except ImportError:
        raise UserError("lenssim calib verify needs OpenCV: pip install opencv-python-headless") from None
    return cv2


def load_gray(path) -> np.ndarray:

    cv2 = _cv2()
    img = read_with_opencv(path)  # a UserError naming the file when it is not a readable image
    if img.dtype != np.uint8:
        img = (img.astype(np.float64) * (255.0 / np.iinfo(img.dtype).max)).round().astype(np.uint8)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return img


def load_png_linear(path) -> np.ndarray:
    """A view's PNG as linear float64 (H, W) in [0, 1]: its green channel (gray: itself) decoded
    from sRGB (:func:`lenssim.base.srgb.srgb_decode`) — the image the saddle refinement reads
    (the tone curve biased the saddle by up to 0.04 px per view; decoded, the PNG did as well as the EXR)."""

    _cv2()
    img = read_with_opencv(path)
    plane = img[..., 1] if img.ndim == 3 else img  # BGR(A): G
    scale = np.iinfo(plane.dtype).max if np.issubdtype(plane.dtype, np.integer) else 1.0
    return srgb_decode(plane.astype(np.float64) / scale)


def load_linear_plane(path) -> np.ndarray:
    """A view's linear EXR as float64 (H, W): its G channel (the dataset's detector channel; Y for
    a one-channel EXR), as rendered (with a [sensor], the radiance before the sensor's noise)."""

    try:
        channels = read_exr(path)[0]
    except OSError as exc:
        raise UserError(f"{path}: cannot read the EXR ({exc})") from None
    plane = channels["RGB"][..., 1] if "RGB" in channels else channels.get("Y")
    if plane is None:
        raise UserError(f"{path}: the EXR has no RGB or Y channels")
    return np.asarray(plane, np.float64)


def stretch_to_8bit(plane) -> np.ndarray:
    """A linear plane stretched to uint8: 0.1th percentile → 0, 99.9th → 255, no sRGB curve."""
    g = np.asarray(plane, np.float64)
    lo, hi = np.nanpercentile(g, [0.1, 99.9])
    return np.clip(np.rint((g - lo) / max(hi - lo, 1e-12) * 255.0), 0, 255).astype(np.uint8)


def load_linear_gray(path) -> np.ndarray:
    """A view's linear EXR as the detector's 8-bit image: its G channel (the dataset's detector
    channel; Y for a one-channel EXR) stretched linearly, 0.1th percentile → 0, 99.9th → 255, no
    sRGB curve (benchmarks/bench_calib_samplers.py: less corner bias than the sRGB PNG from 64 spp on)."""
    return stretch_to_8bit(load_linear_plane(path))


def view_gray(folder: Path, view: dict, detect_on: str = "png") -> np.ndarray:
    """The image a view's target is detected in: its sRGB PNG, or (``detect_on="exr"``) its linear
    EXR (:func:`load_linear_gray`; a dataset made with ``--no-exr`` has none: a UserError)."""
    return view_images(folder, view, detect_on)[0]


def view_images(folder: Path, view: dict, detect_on: str = "png", linear: bool = False):
    """(the 8-bit image the detector reads (:func:`view_gray`), the linear float image the corners are
    refined in or None (``linear=False``)): for ``detect_on="png"`` the PNG (:func:`load_png_linear`),
    for ``"exr"`` the EXR's G plane (:func:`load_linear_plane`)."""
    if detect_on == "png":
        path = folder / view["image"]
        return load_gray(path), (load_png_linear(path) if linear else None)
    if not view.get("exr"):
        raise UserError(
            f"{folder}: view {view.get('index')} has no EXR (the dataset was made with --no-exr); detect on the PNG"
        )
    plane = load_linear_plane(folder / view["exr"])
    return stretch_to_8bit(plane), (plane if linear else None)


#: corner refinements after the detector: "saddle" (:mod:`lenssim.calib.saddle`, checkerboards), "none"
REFINEMENTS = ("saddle", "none")


def detect(gray, target: dict, refine_image=None):
    """(points (M, 2) float64, ids (M,) or None) or (None, None) when the target is not found.
    With ``refine_image`` (a linear float image of the view), a checkerboard's corners are refined
    to its saddle points (:func:`lenssim.calib.saddle.refine_saddles`; a corner whose window holds
    no saddle keeps SB's position)."""
    cv2 = _cv2()
    kind = target["type"]
    size = tuple(int(v) for v in target["pattern_size"])
    if kind == "checkerboard":
        ok, c = cv2.findChessboardCornersSB(gray, size, flags=cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_EXHAUSTIVE)
        if not ok:
            return None, None
        pts = c.reshape(-1, 2).astype(np.float64)
        if refine_image is not None:
            pts = refine_saddles(refine_image, pts)[0]
        return pts, None
    if kind in ("circles", "acircles"):
        flag = cv2.CALIB_CB_SYMMETRIC_GRID if kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
        params = cv2.SimpleBlobDetector_Params()
        params.minArea, params.maxArea = 10, 1e6
        det = cv2.SimpleBlobDetector_create(params)
        ok, c = cv2.findCirclesGrid(gray, size, flags=flag, blobDetector=det)
        return (c.reshape(-1, 2).astype(np.float64), None) if ok else (None, None)

    t = target_from_dict(
        {
            "type": "charuco",
            "cols": target["grid"]["cols"],
            "rows": target["grid"]["rows"],
            "square_mm": target["square_size_m"] * 1e3,
            "dictionary": target["aruco_dictionary"],
        }
    )
    detector = cv2.aruco.CharucoDetector(t.charuco_board())
    cc, ci, _, _ = detector.detectBoard(gray)
    if ci is None or len(ci) < 6:
        return None, None
    return cc.reshape(-1, 2).astype(np.float64), ci.ravel().astype(int)


def match(points, ids, truth_uv, visible):
    """Indices into the truth for each detection (by id, or nearest visible true point)."""
    if ids is not None:
        return ids
    cand = np.where(visible)[0]
    d = np.linalg.norm(points[:, None, :] - truth_uv[None, cand, :], axis=2)
    return cand[np.argmin(d, axis=1)]


#: Coefficients smaller than this are zero (they move no point by 10⁻⁹ px at a 1000 px focal length).
NUMERICALLY_ZERO = 1e-12


def calib_flags(dist_true, dist_model="auto"):
    cv2 = _cv2()
    d = list(dist_true) + [0.0] * 12
    auto = dist_model == "auto"
    if auto:
        dist_model = "rational" if any(abs(x) > 0 for x in d[5:8]) else ("k3" if abs(d[4]) > 0 else "k1k2")
    flags = {"k1k2": cv2.CALIB_FIX_K3, "k3": 0, "rational": cv2.CALIB_RATIONAL_MODEL}[dist_model]
    if auto and abs(d[2]) < NUMERICALLY_ZERO and abs(d[3]) < NUMERICALLY_ZERO:
        # the truth has no tangential terms: fitting them anyway trades them against cx, cy
        # (a lens system's fit gives them as rounding noise: its lens is symmetric about cx, cy)
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    names = {
        "k1k2": ["k1", "k2", "p1", "p2"],
        "k3": ["k1", "k2", "p1", "p2", "k3"],
        "rational": ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"],
    }[dist_model]
    return flags, names, dist_model


#: Where a fit's points come from (``points``): see the module docstring.
POINT_SOURCES = ("auto", "detected", "truth")


def wide_family(cam: dict, dist_model="auto") -> str | None:
    """The wide-angle model a camera is fitted with: ``dist_model`` when it names one of
    :data:`lenssim.calib.wide_calibrate.MODELS`, else (``"auto"``) the truth's model when it is one;
    None: the pinhole + OpenCV distortion path."""
    if dist_model in wc.MODELS:
        return str(dist_model)
    model = (cam.get("distortion") or {}).get("model")
    return model if dist_model == "auto" and model in wc.MODELS else None


def verify_camera(
    folder: Path,
    data: dict,
    cam: dict,
    dist_model="auto",
    max_views=None,
    detect_on="png",
    refine="saddle",
    points=None,
) -> dict:
    family = wide_family(cam, dist_model)
    if family is not None:
        return verify_wide_camera(folder, data, cam, family, max_views, detect_on, refine, points or "auto")
    cv2 = _cv2()
    target = data["target"]
    refine = refine if target["type"] == "checkerboard" else "none"  # X-junction saddles: checkerboards only
    obj = np.asarray(target["object_points"], np.float64)
    errs, objp, imgp, used, view_stats = [], [], [], [], []
    W, H = cam["image_size"]
    points = points or "detected"
    n_truth = 0
    for v in cam["views"][:max_views]:
        truth = np.asarray(v["image_points"], np.float64)
        vis = np.asarray(v["visible"], bool)
        pts, ids = None, None
        if points != "truth":
            gray, linear = view_images(folder, v, detect_on, linear=refine == "saddle")
            pts, ids = detect(gray, target, linear)
        if pts is None:
            if points == "detected" or vis.sum() < 6:
                view_stats.append({"index": v["index"], "detected": 0})
                continue
            n_truth += 1
            objp.append(obj[vis].astype(np.float32))
            imgp.append(truth[vis].astype(np.float32))
            used.append(v["index"])
            view_stats.append({"index": v["index"], "detected": 0, "points": "truth", "used": int(vis.sum())})
            continue
        idx = match(pts, ids, truth, vis)
        e = np.linalg.norm(pts - truth[idx], axis=1)
        errs.append(e)
        objp.append(obj[idx].astype(np.float32))
        imgp.append(pts.astype(np.float32))
        used.append(v["index"])
        view_stats.append(
            {"index": v["index"], "detected": int(len(pts)), "mean_px": float(e.mean()), "max_px": float(e.max())}
        )
    if not objp:
        raise UserError(f"{folder}: the target was detected in no image")
    all_e = np.concatenate(errs) if errs else np.zeros(0)
    K_true = np.asarray(cam["K"], np.float64)
    dist_true = list(cam["distortion"]["dist_coeffs"] or [])
    flags, names, model = calib_flags(dist_true, dist_model)
    nonplanar = not target.get("flat", True)
    K0 = None
    if nonplanar:  # calibrateCamera needs an initial K for non-planar object points
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
        K0 = np.array([[W, 0, W / 2 - 0.5], [0, W, H / 2 - 0.5], [0, 0, 1]], np.float64)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objp, imgp, (int(W), int(H)), K0, None, flags=flags, criteria=crit)
    dist = dist.ravel()
    rows = []
    for name, true, est in (
        ("fx", K_true[0, 0], K[0, 0]),
        ("fy", K_true[1, 1], K[1, 1]),
        ("cx", K_true[0, 2], K[0, 2]),
        ("cy", K_true[1, 2], K[1, 2]),
    ):
        rows.append(
            {
                "param": name,
                "truth": float(true),
                "estimate": float(est),
                "error": float(est - true),
                "relative": float((est - true) / true) if true else None,
            }
        )
    order = ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"]
    for name in names:
        i = order.index(name)
        true = dist_true[i] if i < len(dist_true) else 0.0
        est = float(dist[i]) if i < len(dist) else 0.0
        rows.append(
            {
                "param": name,
                "truth": float(true),
                "estimate": est,
                "error": est - float(true),
                "relative": (est - true) / true if abs(true) >= NUMERICALLY_ZERO else None,
            }
        )
    out = {
        "camera": cam["index"],
        "views_detected": len(used) - n_truth,
        "views": len(cam["views"][:max_views]),
        "points": int(sum(len(p) for p in imgp)),
        "points_source": points,
        "views_truth_points": n_truth,
        "detection_mean_px": float(all_e.mean()) if len(all_e) else None,
        "detection_max_px": float(all_e.max()) if len(all_e) else None,
        "rms_px": float(rms),
        "dist_model": model,
        "detected_on": detect_on,
        "refined": refine,
        "table": rows,
        "K": K.tolist(),
        "dist": dist.tolist(),
        "per_view": view_stats,
        "_obj": objp,
        "_img": imgp,
        "_used": used,
    }
    fit = _lens_system_fit(cam)
    if fit is not None:
        out["lens_system_models"] = lens_system_models(objp, imgp, (int(W), int(H)), K_true, fit, K0, crit)
    return out


# -- wide-angle families --------------------------------------------------------------------------------
#: Per wide family, the OpenCV calibration run before lenssim's own least squares (none: lenssim's only).
OPENCV_WIDE = {"fisheye": "cv2.fisheye.calibrate", "omni": "cv2.omnidir.calibrate", "ucm": "cv2.omnidir.calibrate"}
LENSSIM_FIT = "lenssim least squares"


def wide_visible(view: dict, obj, normals, width, height) -> np.ndarray:
    """A view's visible points for a wide-angle lens: its truth's image points inside the frame,
    facing the camera, those past 90° off the axis included (:func:`lenssim.calib.poses.visible`
    with ``behind``, as dataset.json's ``visible`` counts them)."""
    uv = np.asarray(view["image_points"], np.float64)
    R, t = np.asarray(view["R"], np.float64), np.asarray(view["t"], np.float64)
    return poses.visible(uv, obj @ R.T + t, normals @ R.T, width, height, behind=True)


def _board_normals(target: dict, n: int) -> np.ndarray:
    """The printed surface's normals (target frame) at the board's n points, from the dataset's target
    block (:func:`lenssim.calib.targets.target_from_truth`); a flat board's −z where the block does not
    describe the board (a hand-written dataset)."""
    try:
        board = target_from_truth(target)
        flat = board.flat_points()
        normals = board.surface_normal(flat[:, 0], flat[:, 1])
    except (KeyError, TypeError, ValueError, ConfigError):
        normals = None
    if normals is None or len(normals) != n:
        normals = np.tile([0.0, 0.0, -1.0], (n, 1))
    return normals


def _param_rows(names, truth, estimate, std=None) -> list[dict]:
    rows = []
    for i, name in enumerate(names):
        true = None if truth is None or i >= len(truth) else float(truth[i])
        est = float(estimate[i])
        row = {
            "param": name,
            "truth": true,
            "estimate": est,
            "error": None if true is None else est - true,
            "relative": (est - true) / true if true is not None and abs(true) >= NUMERICALLY_ZERO else None,
        }
        if std is not None:
            row["std"] = float(std[i])
        rows.append(row)
    return rows


def _fit_record(method, family, K_true, truth_coeffs, intrinsics, coeffs, rms, views_used, std=None, **extra) -> dict:
    """One fit's report: truth vs estimate for fx, fy, cx, cy and the model's coefficients (with
    lenssim's fit, each one's standard error ``std``)."""
    names = list(INTRINSICS_NAMES) + list(wc.model(family).params)
    truth = [K_true[0, 0], K_true[1, 1], K_true[0, 2], K_true[1, 2]]
    truth_all = None if truth_coeffs is None else truth + list(truth_coeffs)
    rows = _param_rows(names, truth_all if truth_all is not None else truth, list(intrinsics) + list(coeffs), std)
    fx, fy, cx, cy = intrinsics
    return {
        "method": method,
        "model": family,
        "rms_px": float(rms),
        "views_used": views_used,
        "table": rows,
        "K": [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
        "dist": [float(c) for c in coeffs],
        **extra,
    }


INTRINSICS_NAMES = wc.INTRINSICS


def _rms(family, intrinsics, coeffs, objs, imgs, rvecs, tvecs) -> float:
    """√(mean squared pixel distance) of the points reprojected with lenssim's projection of ``family``."""
    cv2 = _cv2()
    d2 = []
    for obj, img, r, t in zip(objs, imgs, rvecs, tvecs, strict=True):
        R = cv2.Rodrigues(np.asarray(r, np.float64).reshape(3))[0]
        uv = wc.pixels(
            family, np.asarray(obj, np.float64) @ R.T + np.asarray(t, np.float64).reshape(3), intrinsics, coeffs
        )
        d2.append(((uv - img) ** 2).sum(axis=1))
    return float(np.sqrt(np.mean(np.concatenate(d2))))


def _cv2_fisheye(objs, imgs, size, guess=None):
    """cv2.fisheye.calibrate (skew fixed at 0, extrinsics recomputed): OpenCV's own start, or
    ``guess`` = (intrinsics, coeffs) with CALIB_USE_INTRINSIC_GUESS."""
    cv2 = _cv2()
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    K0, D0 = np.zeros((3, 3)), np.zeros((4, 1))
    if guess is not None:
        (fx, fy, cx, cy), c = guess
        K0 = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        D0 = np.asarray(c, np.float64).reshape(4, 1)
        flags |= cv2.fisheye.CALIB_USE_INTRINSIC_GUESS
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
        [o.reshape(-1, 1, 3) for o in objs], [i.reshape(-1, 1, 2) for i in imgs], size, K0, D0, flags=flags,
        criteria=crit,
    )  # fmt: skip
    intr = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    return intr, tuple(float(v) for v in D.ravel()), list(rvecs), list(tvecs), list(range(len(objs))), float(rms)


def _cv2_omnidir(objs, imgs, size, ucm: bool, guess=None):
    """cv2.omnidir.calibrate (skew fixed at 0; the ucm: k1, k2, p1, p2 fixed at 0): OpenCV's own
    start, or ``guess`` = (intrinsics, (xi, k1, k2, p1, p2)) with CALIB_USE_GUESS. Returns the views
    it used (its idx) too."""
    cv2 = _cv2()
    om = cv2.omnidir
    flags = om.CALIB_FIX_SKEW
    if ucm:
        flags |= om.CALIB_FIX_K1 | om.CALIB_FIX_K2 | om.CALIB_FIX_P1 | om.CALIB_FIX_P2
    K0, xi0, D0 = np.zeros((3, 3)), np.zeros((1, 1)), np.zeros((1, 4))
    if guess is not None:
        (fx, fy, cx, cy), c = guess
        K0 = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        xi0 = np.array([[float(c[0])]])
        D0 = np.asarray((list(c[1:]) + [0.0] * 4)[:4], np.float64).reshape(1, 4)
        flags |= om.CALIB_USE_GUESS
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 300, 1e-12)
    rms, K, xi, D, rvecs, tvecs, idx = om.calibrate(
        [o.reshape(1, -1, 3) for o in objs], [i.reshape(1, -1, 2) for i in imgs], size, K0, xi0, D0, flags, crit
    )
    used = [int(i) for i in np.asarray(idx).ravel()] if idx is not None else list(range(len(objs)))
    intr = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    xi_v = float(np.asarray(xi).ravel()[0])
    coeffs = (xi_v,) if ucm else (xi_v, *[float(v) for v in np.asarray(D).ravel()[:4]])
    return intr, coeffs, list(rvecs), list(tvecs), used, float(rms)


#: cv2.fisheye.calibrate starts every view from a homography of its points undistorted onto the
#: pinhole plane, which fails on points near and past 90°: from lenssim's start it gets only the points
#: within this angle off the axis by lenssim's fit (by the start itself, 80° was up to 115°: it failed).
FISHEYE_CONE_DEG = 80.0


def _within_cone(family, objs, imgs, intrinsics, coeffs, max_deg, min_points=10):
    """The views' points whose rays (unprojected with ``intrinsics``, ``coeffs``) are within
    ``max_deg`` of the axis; views left with fewer than ``min_points`` are dropped. Returns
    (objs, imgs, kept view indices, points left out)."""
    o, i, kept, left = [], [], [], 0
    for k, (ob, im) in enumerate(zip(objs, imgs, strict=True)):
        rays = wc.unproject(family, im, intrinsics, coeffs)
        with np.errstate(invalid="ignore"):
            inside = np.degrees(np.arccos(np.clip(rays[:, 2], -1.0, 1.0))) < max_deg
        if inside.sum() >= min_points:
            o.append(ob[inside])
            i.append(im[inside])
            kept.append(k)
            left += int((~inside).sum())
        else:
            left += len(ob)
    return o, i, kept, left


def _opencv_wide_fit(family, objs, imgs, size, K_true, truth_coeffs, lenssim_fit):
    """The family's OpenCV calibration (:data:`OPENCV_WIDE`), tried in turn until one ends within
    twice lenssim's RMS (+0.01 px): OpenCV's own start on every point; lenssim's starting point (its
    :func:`lenssim.calib.wide_calibrate.initial_guess`, no truth) with CALIB_USE_INTRINSIC_GUESS /
    CALIB_USE_GUESS — for cv2.fisheye on the points within :data:`FISHEYE_CONE_DEG` of the axis by
    lenssim's fit (its per-view homography start fails on points near and past 90°). Else the lowest
    RMS of them is kept. The RMS is lenssim's projection of the OpenCV estimate on the points it used."""
    cv2 = _cv2()
    method = OPENCV_WIDE[family]
    tries: list[tuple] = []
    plans: list[tuple] = [("OpenCV's", None, None)]
    if lenssim_fit is not None:
        start = lenssim_fit.initial
        intr0, c0 = tuple(start["intrinsics"]), tuple(start["coeffs"])
        guess = (intr0, (c0[0], 0.0, 0.0, 0.0, 0.0) if family == "ucm" else c0)
        cone = (lenssim_fit.intrinsics, lenssim_fit.coeffs) if family == "fisheye" else None
        plans.append(("lenssim's (no truth)", guess, cone))
    notes = []
    for label, guess, cone in plans:
        if tries and tries[-1][0] <= _good_enough(lenssim_fit):
            break
        o, i, kept, left = objs, imgs, list(range(len(objs))), 0
        if cone is not None:
            o, i, kept, left = _within_cone(family, objs, imgs, *cone, FISHEYE_CONE_DEG)
            if len(o) < 3:
                notes.append(f"{label} start: fewer than 3 views within {FISHEYE_CONE_DEG:g}° of the axis")
                continue
        try:
            if family == "fisheye":
                intr, coeffs, rvecs, tvecs, used, tool_rms = _cv2_fisheye(o, i, size, guess)
            else:
                intr, coeffs, rvecs, tvecs, used, tool_rms = _cv2_omnidir(o, i, size, family == "ucm", guess)
        except cv2.error as exc:
            notes.append(f"{label} start: {str(exc).strip().splitlines()[-1].strip('> ')[:200]}")
            continue
        if not used:
            notes.append(f"{label} start: no view passed its initialisation")
            continue
        rms = _rms(family, intr, coeffs, [o[k] for k in used], [i[k] for k in used], rvecs, tvecs)
        if not np.isfinite(rms):
            notes.append(f"{label} start: non-finite reprojection")
            continue
        points = int(sum(len(i[k]) for k in used))
        extra = {"points_used": points, "points_left_out": int(sum(len(p) for p in imgs)) - points}
        # (left out of those given: lenssim's outlier rejection comes before, in points_rejected of its fit)
        if cone is not None:
            extra["cone_deg"] = FISHEYE_CONE_DEG
        tries.append((rms, label, intr, coeffs, len(used), tool_rms, extra))
    if not tries:
        return {"method": method, "model": family, "error": "; ".join(notes) or "failed"}
    good = [t for t in tries if t[0] <= _good_enough(lenssim_fit)]
    rms, label, intr, coeffs, n_used, tool_rms, extra = good[0] if good else min(tries, key=lambda x: x[0])
    return _fit_record(
        method, family, K_true, truth_coeffs, intr, coeffs, rms, n_used, start=label, tool_rms_px=tool_rms,
        notes=notes, **extra,
    )  # fmt: skip


def _good_enough(lenssim_fit) -> float:
    return math.inf if lenssim_fit is None else 2.0 * lenssim_fit.rms_px + 0.01


def verify_wide_camera(
    folder: Path, data: dict, cam: dict, family: str, max_views=None, detect_on="png", refine="saddle", points="auto"
) -> dict:
    """:func:`verify_camera` for a wide-angle model family (the module docstring): detections (or the
    truth's points, ``points``), then the family's fits (:data:`OPENCV_WIDE`, lenssim's own)."""
    if points not in POINT_SOURCES:
        raise UserError(f"points: must be one of {', '.join(POINT_SOURCES)} (got {points!r})")
    target = data["target"]
    refine = refine if target["type"] == "checkerboard" else "none"
    obj = np.asarray(target["object_points"], np.float64)
    normals = _board_normals(target, len(obj))
    W, H = (int(v) for v in cam["image_size"])
    errs, objp, imgp, used, view_stats = [], [], [], [], []
    n_truth = 0
    for v in cam["views"][:max_views]:
        truth = np.asarray(v["image_points"], np.float64)
        vis = wide_visible(v, obj, normals, W, H)
        pts, ids = None, None
        if points != "truth":
            gray, linear = view_images(folder, v, detect_on, linear=refine == "saddle")
            pts, ids = detect(gray, target, linear)
        if pts is not None:
            idx = match(pts, ids, truth, vis)
            e = np.linalg.norm(pts - truth[idx], axis=1)
            errs.append(e)
            objp.append(obj[idx])
            imgp.append(pts)
            stat = {
                "points": "detected",
                "detected": int(len(pts)),
                "mean_px": float(e.mean()),
                "max_px": float(e.max()),
            }
        elif points == "detected" or vis.sum() < 6:
            view_stats.append({"index": v["index"], "detected": 0, "points": None})
            continue
        else:
            n_truth += 1
            objp.append(obj[vis])
            imgp.append(truth[vis])
            stat = {"points": "truth", "detected": 0, "used": int(vis.sum())}
        used.append(v["index"])
        view_stats.append({"index": v["index"], **stat})
    if not objp:
        raise UserError(
            f"{folder}: the target was detected in no image"
            + ("" if points == "auto" else " (--points auto uses the truth's points where detection fails)")
        )
    all_e = np.concatenate(errs) if errs else np.zeros(0)
    K_true = np.asarray(cam["K"], np.float64)
    truth_model = (cam.get("distortion") or {}).get("model")
    truth_coeffs = list(cam["distortion"].get("dist_coeffs") or []) if truth_model == family else None
    size = (W, H)
    fits = []
    lenssim_fit = None
    lenssim_record: dict
    objp_in, imgp_in = objp, imgp
    try:
        lenssim_fit = wc.calibrate(family, objp, imgp, size)
        objp_in = [o[k] for o, k in zip(objp, lenssim_fit.inliers, strict=True)]
        imgp_in = [i[k] for i, k in zip(imgp, lenssim_fit.inliers, strict=True)]
        lenssim_record = _fit_record(
            LENSSIM_FIT, family, K_true, truth_coeffs, lenssim_fit.intrinsics, lenssim_fit.coeffs,
            lenssim_fit.rms_px, len(objp), std=lenssim_fit.std, start=lenssim_fit.initial,
            evaluations=lenssim_fit.nfev, converged=lenssim_fit.success, message=lenssim_fit.message,
            points_used=int(sum(len(i) for i in imgp_in)), points_rejected=lenssim_fit.rejected,
        )  # fmt: skip
    except (ValueError, np.linalg.LinAlgError) as exc:
        lenssim_record = {"method": LENSSIM_FIT, "model": family, "error": str(exc)}
    if family in OPENCV_WIDE:  # on the points lenssim's fit kept (its outlier rejection)
        fits.append(_opencv_wide_fit(family, objp_in, imgp_in, size, K_true, truth_coeffs, lenssim_fit))
    fits.append(lenssim_record)
    ok = [f for f in fits if "error" not in f]
    if not ok:
        raise UserError(f"{folder}: camera {cam['index']}: every {family} calibration failed: " + "; ".join(
            f"{f['method']}: {f['error']}" for f in fits))  # fmt: skip
    primary = ok[0]
    return {
        "camera": cam["index"],
        "views_detected": len(used) - n_truth,
        "views": len(cam["views"][:max_views]),
        "views_truth_points": n_truth,
        "points": int(sum(len(p) for p in imgp)),
        "points_source": points,
        "detection_mean_px": float(all_e.mean()) if len(all_e) else None,
        "detection_max_px": float(all_e.max()) if len(all_e) else None,
        "rms_px": primary["rms_px"],
        "dist_model": family,
        "family": family,
        "method": primary["method"],
        "detected_on": detect_on,
        "refined": refine,
        "table": primary["table"],
        "K": primary["K"],
        "dist": primary["dist"],
        "fits": fits,
        "per_view": view_stats,
        "_obj": objp,
        "_img": imgp,
        "_used": used,
    }


#: OpenCV's models for a lens system: coefficient count → calibrateCamera flags (by name).
LENS_SYSTEM_MODELS = {
    "opencv5": ((), 5),
    "opencv8": (("CALIB_RATIONAL_MODEL",), 8),
    "opencv14": (("CALIB_RATIONAL_MODEL", "CALIB_THIN_PRISM_MODEL", "CALIB_TILTED_MODEL"), 14),
}


def _lens_system_fit(cam: dict):
    """The G channel's OpenCV fits of a lens-system camera's truth, or None (not a lens system)."""
    lens = cam.get("lens")
    if not (isinstance(lens, dict) and isinstance(lens.get("system"), dict)):
        return None
    fit = lens["system"].get("opencv_fit") or {}
    return ((fit.get("channels") or {}).get("G")) or {}


def lens_system_models(objp, imgp, size, K_true, fit: dict, K0=None, crit=None) -> list[dict]:
    """Per OpenCV model (5, 8, 14 coefficients): cv2.calibrateCamera on the detections with that
    model, its RMS and K error, next to the truth fit's RMS and maximum residual (G chief rays)."""
    cv2 = _cv2()
    rows = []
    for name, (flag_names, n) in LENS_SYSTEM_MODELS.items():
        flags = 0
        for f in flag_names:
            flags |= getattr(cv2, f)
        if K0 is not None:
            flags |= cv2.CALIB_USE_INTRINSIC_GUESS
        rms, K, dist, _, _ = cv2.calibrateCamera(
            objp, imgp, size, None if K0 is None else K0.copy(), None, flags=flags, criteria=crit
        )
        truth = fit.get(name) or {}
        rows.append(
            {
                "model": name,
                "coefficients": n,
                "rms_px": float(rms),
                "dist": dist.ravel()[:n].tolist(),
                "K": K.tolist(),
                "fx_error": float(K[0, 0] - K_true[0, 0]),
                "fy_error": float(K[1, 1] - K_true[1, 1]),
                "cx_error": float(K[0, 2] - K_true[0, 2]),
                "cy_error": float(K[1, 2] - K_true[1, 2]),
                "truth_fit_rms_px": truth.get("rms_px"),
                "truth_fit_max_px": truth.get("max_px"),
                "truth_fit_dist": truth.get("dist_coeffs"),
            }
        )
    return rows


def _numbers(value, shape: tuple, what: str, where, finite: bool = True) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (``-1``: any length), raising ``where(message)``."""
    try:
        arr = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        raise where(f"must be {what} (got {value!r:.80})") from None
    if (
        arr.ndim != len(shape)
        or any(n not in (-1, m) for n, m in zip(shape, arr.shape, strict=True))
        or (finite and not np.isfinite(arr).all())
    ):
        raise where(f"must be {what} (got {value!r:.80})")
    return arr


def _check_dataset(path, data: dict) -> None:
    """The keys verify reads, each of the shape it needs: a ConfigError naming ``path`` and the key
    otherwise (a hand-edited or foreign dataset.json was a KeyError/TypeError traceback)."""

    src = str(path)

    def at(key):
        return lambda message: ConfigError(src, key, message)

    target = data.get("target")
    if not isinstance(target, dict):
        raise ConfigError(src, "target", "missing (the board: type, pattern_size, object_points)")
    kinds = ("checkerboard", "circles", "acircles", "charuco")
    if target.get("type") not in kinds:
        raise ConfigError(src, "target.type", f"must be one of {', '.join(kinds)} (got {target.get('type')!r:.40})")
    size = _numbers(
        target.get("pattern_size"), (2,), "[cols, rows]: two whole numbers 2..1000", at("target.pattern_size")
    )
    if not all(v == int(v) and 2 <= v <= 1000 for v in size):
        raise ConfigError(src, "target.pattern_size", f"must be two whole numbers 2..1000 (got {size.tolist()})")
    n_points = len(
        _numbers(
            target.get("object_points"),
            (-1, 3),
            "a list of [x, y, z] board points in metres",
            at("target.object_points"),
        )
    )
    if target["type"] == "charuco":
        grid = target.get("grid")
        if not (
            isinstance(grid, dict)
            and all(isinstance(grid.get(k), int) and 3 <= grid[k] <= 1000 for k in ("cols", "rows"))
        ):
            raise ConfigError(src, "target.grid", f"must hold whole numbers cols and rows 3..1000 (got {grid!r:.80})")
        if not isinstance(target.get("aruco_dictionary"), str):
            raise ConfigError(src, "target.aruco_dictionary", "must be an OpenCV ArUco dictionary name")
        square = target.get("square_size_m")
        if isinstance(square, bool) or not isinstance(square, (int, float)) or not 0 < square < 1e3:
            raise ConfigError(src, "target.square_size_m", f"must be a number of metres > 0 (got {square!r:.40})")
    for j, cam in enumerate(data["cameras"]):
        c = f"cameras[{j}]"
        _numbers(cam["K"], (3, 3), "a 3x3 matrix of finite numbers", at(f"{c}.K"))
        wh = _numbers(cam["image_size"], (2,), "[width, height] in pixels", at(f"{c}.image_size"))
        if not all(v == int(v) and 1 <= v <= 65536 for v in wh):
            raise ConfigError(src, f"{c}.image_size", f"must be two whole numbers 1..65536 (got {wh.tolist()})")
        dist = cam["distortion"]
        if not isinstance(dist, dict) or not (dist.get("dist_coeffs") is None or isinstance(dist["dist_coeffs"], list)):
            raise ConfigError(src, f"{c}.distortion", "must be a table with dist_coeffs, a list of numbers")
        _numbers(dist.get("dist_coeffs") or [], (-1,), "a list of finite numbers", at(f"{c}.distortion.dist_coeffs"))
        if j > 0:
            _numbers(cam.get("R_from_cam0"), (3, 3), "a 3x3 rotation", at(f"{c}.R_from_cam0"))
            _numbers(cam.get("T_from_cam0"), (-1,), "a translation [x, y, z]", at(f"{c}.T_from_cam0"))
        if not cam["views"]:
            raise ConfigError(src, f"{c}.views", "must list at least one view")
        for v, view in enumerate(cam["views"]):
            w = f"{c}.views[{v}]"
            if not isinstance(view.get("index"), int) or isinstance(view.get("index"), bool):
                raise ConfigError(src, f"{w}.index", f"must be a whole number (got {view.get('index')!r:.40})")
            uv = _numbers(
                view.get("image_points"),
                (n_points, 2),
                f"a list of {n_points} [u, v] pixel positions, one per board point",
                at(f"{w}.image_points"),
                finite=False,  # a wide lens's point outside its field has none: [null, null]
            )
            vis = view.get("visible")
            if not (isinstance(vis, list) and len(vis) == n_points and all(isinstance(b, bool) for b in vis)):
                raise ConfigError(src, f"{w}.visible", f"must be a list of {n_points} true/false, one per board point")
            if not np.isfinite(uv[np.asarray(vis, bool)]).all():
                k = int(np.flatnonzero(~np.isfinite(uv).all(axis=1) & np.asarray(vis, bool))[0])
                raise ConfigError(
                    src,
                    f"{w}.image_points",
                    f"point {k} is visible but has no finite [u, v] (null is for points that are not visible)",
                )
            _numbers(view.get("R"), (3, 3), "a 3x3 rotation", at(f"{w}.R"))
            _numbers(view.get("t"), (3,), "a translation [x, y, z]", at(f"{w}.t"))


def read_dataset(path) -> dict:
    """``dataset.json``, checked to be a lenssim dataset with its cameras and their views
    (each view's image inside the dataset folder) and every key verify reads of its shape
    (:func:`_check_dataset`); a one-line UserError naming the file (and key) otherwise."""
    import json

    try:
        data = json.loads(inputfile.read_text(path))
    except (inputfile.NotReadable, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not a JSON file ({exc})") from None
    except RecursionError:
        raise UserError(f"{path}: not a JSON file ({inputfile.NESTED_TOO_DEEPLY})") from None
    if not isinstance(data, dict) or not str(data.get("format", "")).startswith("lenssim-calib-dataset/"):
        raise UserError(f'{path}: not a lenssim calib dataset (no "format": "lenssim-calib-dataset/1")')
    cams = data.get("cameras")
    if not isinstance(cams, list) or not cams:
        raise UserError(f"{path}: cameras: must be a non-empty list")
    folder = Path(path).parent.resolve()
    for j, cam in enumerate(cams):
        for key in ("index", "K", "image_size", "views", "distortion"):
            if not isinstance(cam, dict) or key not in cam:
                raise UserError(f"{path}: cameras[{j}].{key}: missing")
        if not isinstance(cam["views"], list) or not all(isinstance(view, dict) for view in cam["views"]):
            raise UserError(f"{path}: cameras[{j}].views: must be a list of view tables")
        for v, view in enumerate(cam["views"]):
            image = view.get("image") if isinstance(view, dict) else None
            if not isinstance(image, str) or not (folder / image).resolve().is_relative_to(folder):
                raise UserError(f"{path}: cameras[{j}].views[{v}].image: must name a file inside {folder}")
            if not (folder / image).is_file():
                raise UserError(f"{path}: cameras[{j}].views[{v}].image: {folder / image}: file not found")
    _check_dataset(path, data)
    return data


def verify(
    folder,
    dist_model="auto",
    max_views=None,
    dlt_view=0,
    detect_on="png",
    refine="saddle",
    points=None,
    detections=False,
) -> dict:
    """Check a dataset folder (the module docstring). points: where the fits' points come from,
    one of :data:`POINT_SOURCES`; None: "detected" for a pinhole-type camera, "auto" for a wide one.
    ``detections``: also the points each view's fits used, under ``detections``
    (:func:`detections_of`)."""
    if points is not None and points not in POINT_SOURCES:
        raise UserError(f"--points: must be one of {', '.join(POINT_SOURCES)} (got {points!r})")
    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder (give a dataset folder written by lenssim calib make)")
    if not (folder / "dataset.json").is_file():
        raise UserError(f"{folder}: no dataset.json (not a lenssim calib dataset)")
    data = read_dataset(folder / "dataset.json")
    results = [
        verify_camera(folder, data, cam, dist_model, max_views, detect_on, refine, points) for cam in data["cameras"]
    ]
    out: dict[str, object] = {"cameras": results, "stereo": []}
    if len(results) > 1 and any("fits" in r for r in results):
        out["stereo_note"] = "no stereo check for wide-angle cameras (cv2.stereoCalibrate is the pinhole model's)"
    elif len(results) > 1:
        out["stereo"] = [stereo_check(data, results[0], r) for r in results[1:]]
    out["dlt"] = dlt_check(data, data["cameras"][0], dlt_view)
    if detections:
        out["detections"] = detections_of(data, results)
    for r in results:
        for k in ("_obj", "_img", "_used"):
            r.pop(k)
    return out


def detections_of(data: dict, results: list[dict]) -> dict:
    """The points each camera's fits used, per view, as ``lenssim fit --corners`` reads them
    (:mod:`lenssim.frame.corners`): ``{"views": [{"camera", "index", "image", "points":
    "detected" | "truth", "points_world_m", "pixels"}]}`` (the target's frame is the world frame:
    the dataset's object points are world points)."""
    views = []
    for j, (cam, r) in enumerate(zip(data["cameras"], results, strict=True)):
        by_index = {v["index"]: v for v in cam["views"]}
        truth_views = {s["index"] for s in r.get("per_view", ()) if s.get("points") == "truth"}
        for index, obj, img in zip(r["_used"], r["_obj"], r["_img"], strict=True):
            views.append(
                {
                    "camera": j,
                    "index": int(index),
                    "image": by_index[index].get("image"),
                    "points": "truth" if index in truth_views else "detected",
                    "points_world_m": np.asarray(obj, np.float64).tolist(),
                    "pixels": np.asarray(img, np.float64).tolist(),
                }
            )
    return {"views": views}


def stereo_check(data, r0, rj) -> dict:
    """``cv2.stereoCalibrate`` on the views both cameras detected (intrinsics from each
    camera's own calibration, fixed); the recovered R, T vs. the rig truth."""
    cv2 = _cv2()
    j = rj["camera"]
    common = sorted(set(r0["_used"]) & set(rj["_used"]))
    obj, p0, pj = [], [], []
    for v in common:
        a, b = r0["_used"].index(v), rj["_used"].index(v)
        # the same target points in both: intersect by object point
        oa = {tuple(np.round(o, 9)): k for k, o in enumerate(r0["_obj"][a])}
        pairs = [(oa[tuple(np.round(o, 9))], k) for k, o in enumerate(rj["_obj"][b]) if tuple(np.round(o, 9)) in oa]
        if len(pairs) < 6:
            continue
        ia, ib = np.array(pairs).T
        obj.append(r0["_obj"][a][ia])
        p0.append(r0["_img"][a][ia])
        pj.append(rj["_img"][b][ib])
    cam0, camj = data["cameras"][0], data["cameras"][j]
    size = tuple(int(x) for x in cam0["image_size"])
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, _, _, _, _, R, T, _, _ = cv2.stereoCalibrate(
        obj,
        p0,
        pj,
        np.asarray(r0["K"]),
        np.asarray(r0["dist"]),
        np.asarray(rj["K"]),
        np.asarray(rj["dist"]),
        size,
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=crit,
    )
    R_true = np.asarray(camj["R_from_cam0"])
    T_true = np.asarray(camj["T_from_cam0"])
    cosang = (np.trace(R.T @ R_true) - 1) / 2
    b_true, b_est = float(np.linalg.norm(T_true)), float(np.linalg.norm(T))
    return {
        "pair": [0, j],
        "views": len(obj),
        "rms_px": float(rms),
        "R": R.tolist(),
        "T": T.ravel().tolist(),
        "R_true": R_true.tolist(),
        "T_true": T_true.tolist(),
        "baseline_true_m": b_true,
        "baseline_est_m": b_est,
        "baseline_rel_error": (b_est - b_true) / b_true if b_true else None,
        "rotation_error_deg": float(np.degrees(np.arccos(np.clip(cosang, -1, 1)))),
    }


def dlt_check(data, cam, view_index=0) -> dict:
    """The DLT (Hartley & Zisserman §7.1) on one view's true 3D–2D pairs (the 2D truth *undistorted* to the ideal
    pinhole, since P = K[R|t] has no distortion). Non-coplanar points (a bent or wavy target)
    give the 11-parameter P; a flat target is degenerate for it and gives the 8-parameter
    homography, compared with K[r1 r2 t]. A view with fewer than 6 points in front of the lens plane
    (dataset.json's ``visible``) gives way to the first view with more."""

    views = cam["views"]
    if sum(views[view_index]["visible"]) < 6:  # (a wide lens's view can lie past 90° off the axis)
        view_index = next((k for k, w in enumerate(views) if sum(w["visible"]) >= 6), view_index)
    v = views[view_index]
    obj = np.asarray(data["target"]["object_points"], np.float64)
    vis = np.asarray(v["visible"], bool)
    K = np.asarray(cam["K"])
    R, t = np.asarray(v["R"]), np.asarray(v["t"])
    P_true = K @ np.column_stack([R, t])
    # ideal (undistorted) positions of the same points: the projection P·X itself
    uvw = obj @ P_true[:, :3].T + P_true[:, 3]
    ideal = uvw[:, :2] / uvw[:, 2:3]
    X, x = obj[vis], ideal[vis]
    if dlt.is_coplanar(X):
        H = dlt.estimate_homography(X[:, :2], x)
        H_true = K @ np.column_stack([R[:, 0], R[:, 1], t])
        H_true = H_true / H_true[2, 2]
        return {
            "view": view_index,
            "kind": "homography (planar target: the 11-parameter DLT is degenerate)",
            "relative_error": float(np.linalg.norm(H - H_true) / np.linalg.norm(H_true)),
            "reprojection_max_px": float(dlt.reprojection_error(H, X[:, :2], x).max()),
            "estimate": H.tolist(),
            "truth": H_true.tolist(),
        }
    P = dlt.estimate_projection(X, x)
    Pn = P_true / P_true[2, 3]
    return {
        "view": view_index,
        "kind": "projection matrix P (11 parameters, P[2,3] = 1)",
        "relative_error": float(np.linalg.norm(P - Pn) / np.linalg.norm(Pn)),
        "reprojection_max_px": float(dlt.reprojection_error(P, X, x).max()),
        "estimate": P.tolist(),
        "truth": Pn.tolist(),
    }


def _table_lines(rows) -> list[str]:
    std = any("std" in row for row in rows)
    lines = [
        f"  {'param':<6} {'truth':>14} {'estimate':>14} {'error':>12} {'relative':>10}"
        + (f" {'±1σ':>12}" if std else "")
    ]
    for row in rows:
        rel = f"{100 * row['relative']:+.4f}%" if row["relative"] is not None else "—"
        true = "—" if row["truth"] is None else f"{row['truth']:.6f}"
        err = "—" if row["error"] is None else f"{row['error']:+.6f}"
        sd = f" {row['std']:>12.6f}" if std and "std" in row else ""
        lines.append(f"  {row['param']:<6} {true:>14} {row['estimate']:>14.6f} {err:>12} {rel:>10}{sd}")
    return lines


def _camera_headline(r: dict) -> str:
    detected = (
        f"detected vs. true: mean {r['detection_mean_px']:.4f} px, max {r['detection_max_px']:.4f} px"
        if r.get("detection_mean_px") is not None
        else "no detections used"
    )
    truth = r.get("views_truth_points") or 0
    source = (
        f" + the truth's points in {truth} view{'s' if truth != 1 else ''} (detection failed there)"
        if truth and r.get("points_source") != "truth"
        else (" (the truth's points, --points truth)" if r.get("points_source") == "truth" else "")
    )
    return (
        f"camera {r['camera']}: target detected in {r['views_detected']}/{r['views']} views{source}, "
        f"{r['points']} points{'' if r.get('refined', 'none') == 'none' else ' (saddle-refined)'}; {detected}"
    )


def format_report(rep: dict) -> str:
    lines = []
    for r in rep["cameras"]:
        lines.append(_camera_headline(r))
        if "fits" in r:
            for f in r["fits"]:
                if "error" in f:
                    lines.append(f"  {f['method']} ({f['model']}): failed: {f['error']}")
                    continue
                start = f.get("start")
                how = f"start: {start}" if isinstance(start, str) else "start: no truth, field search"
                out = []
                if f.get("points_rejected"):
                    out.append(f"{f['points_rejected']} outlier points left out")
                if f.get("points_left_out"):
                    out.append(f"{f['points_left_out']} points past {f.get('cone_deg', 0):g}° left out")
                lines.append(
                    f"  {f['method']} ({f['model']}, {f['views_used']} views, {how}"
                    f"{''.join('; ' + o for o in out)}): RMS reprojection {f['rms_px']:.4f} px"
                )
                lines += _table_lines(f["table"])
            continue
        lines.append(f"  cv2.calibrateCamera ({r['dist_model']}): RMS reprojection {r['rms_px']:.4f} px")
        lines += _table_lines(r["table"])
        if r.get("lens_system_models"):
            lines.append(
                "  lens system: how well each OpenCV model fits (truth fit: K fixed, G chief rays over the "
                "whole field; calibration: cv2.calibrateCamera on the detections)"
            )
            lines.append(
                f"  {'model':<9} {'fit RMS px':>11} {'fit max px':>11} {'calib RMS px':>13} "
                f"{'fx error':>10} {'cx error':>10}"
            )
            for m in r["lens_system_models"]:
                fit_rms = "—" if m["truth_fit_rms_px"] is None else f"{m['truth_fit_rms_px']:.3e}"
                fit_max = "—" if m["truth_fit_max_px"] is None else f"{m['truth_fit_max_px']:.3e}"
                lines.append(
                    f"  {m['model']:<9} {fit_rms:>11} {fit_max:>11} {m['rms_px']:>13.5f} "
                    f"{m['fx_error']:>+10.4f} {m['cx_error']:>+10.4f}"
                )
    if rep.get("stereo_note"):
        lines.append(f"stereo: {rep['stereo_note']}")
    for s in rep["stereo"]:
        lines.append(
            f"stereo cam0–cam{s['pair'][1]} (cv2.stereoCalibrate, {s['views']} views): "
            f"RMS {s['rms_px']:.4f} px; "
            f"baseline truth {s['baseline_true_m']:.6f} m, estimate {s['baseline_est_m']:.6f} m "
            f"({100 * s['baseline_rel_error']:+.4f}%); rotation error {s['rotation_error_deg']:.4f}°"
        )
    d = rep.get("dlt")
    if d:
        lines.append(
            f"DLT (view {d['view']}, {d['kind']}): relative error {d['relative_error']:.2e}, "
            f"max reprojection {d['reprojection_max_px']:.2e} px"
        )
    return "\n".join(lines)
