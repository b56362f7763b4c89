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
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.base import inputfile
from lenssim.base.errors import ConfigError, UserError
from lenssim.base.exr import read_exr
from lenssim.base.imagefile import read_with_opencv
from lenssim.base.srgb import srgb_decode
from lenssim.calib import dlt
from lenssim.calib.saddle import refine_saddles
from lenssim.calib.targets import target_from_dict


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


def verify_camera(
    folder: Path, data: dict, cam: dict, dist_model="auto", max_views=None, detect_on="png", refine="saddle"
) -> dict:
    cv2 = _cv2()
    target = data["target"]
    refine = refine if target["type"] == "checkerboard" else "none"  # X-junction saddles: checkerboards only
    obj = np.asarray(target["object_points"], np.float64)
    errs, objp, imgp, used, view_stats = [], [], [], [], []
    W, H = cam["image_size"]
    for v in cam["views"][:max_views]:
        gray, linear = view_images(folder, v, detect_on, linear=refine == "saddle")
        pts, ids = detect(gray, target, linear)
        truth = np.asarray(v["image_points"], np.float64)
        vis = np.asarray(v["visible"], bool)
        if pts is None:
            view_stats.append({"index": v["index"], "detected": 0})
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
    if not errs:
        raise UserError(f"{folder}: the target was detected in no image")
    all_e = np.concatenate(errs)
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
        "views_detected": len(used),
        "views": len(cam["views"][:max_views]),
        "points": int(len(all_e)),
        "detection_mean_px": float(all_e.mean()),
        "detection_max_px": float(all_e.max()),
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
            _numbers(
                view.get("image_points"),
                (n_points, 2),
                f"a list of {n_points} [u, v] pixel positions, one per board point",
                at(f"{w}.image_points"),
            )
            vis = view.get("visible")
            if not (isinstance(vis, list) and len(vis) == n_points and all(isinstance(b, bool) for b in vis)):
                raise ConfigError(src, f"{w}.visible", f"must be a list of {n_points} true/false, one per board point")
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


def verify(folder, dist_model="auto", max_views=None, dlt_view=0, detect_on="png", refine="saddle") -> dict:
    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder (give a dataset folder written by lenssim calib make)")
    if not (folder / "dataset.json").is_file():
        raise UserError(f"{folder}: no dataset.json (not a lenssim calib dataset)")
    data = read_dataset(folder / "dataset.json")
    results = [verify_camera(folder, data, cam, dist_model, max_views, detect_on, refine) for cam in data["cameras"]]
    out: dict[str, object] = {"cameras": results, "stereo": []}
    if len(results) > 1:
        out["stereo"] = [stereo_check(data, results[0], r) for r in results[1:]]
    out["dlt"] = dlt_check(data, data["cameras"][0], dlt_view)
    for r in results:
        for k in ("_obj", "_img", "_used"):
            r.pop(k)
    return out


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
    homography, compared with K[r1 r2 t]."""

    v = cam["views"][view_index]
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


def format_report(rep: dict) -> str:
    lines = []
    for r in rep["cameras"]:
        lines.append(
            f"camera {r['camera']}: target detected in {r['views_detected']}/{r['views']} views, "
            f"{r['points']} points{'' if r.get('refined', 'none') == 'none' else ' (saddle-refined)'}; "
            f"detected vs. true: mean {r['detection_mean_px']:.4f} px, "
            f"max {r['detection_max_px']:.4f} px"
        )
        lines.append(f"  cv2.calibrateCamera ({r['dist_model']}): RMS reprojection {r['rms_px']:.4f} px")
        lines.append(f"  {'param':<6} {'truth':>14} {'estimate':>14} {'error':>12} {'relative':>10}")
        for row in r["table"]:
            rel = f"{100 * row['relative']:+.4f}%" if row["relative"] is not None else "—"
            lines.append(
                f"  {row['param']:<6} {row['truth']:>14.6f} {row['estimate']:>14.6f} {row['error']:>+12.6f} {rel:>10}"
            )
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
