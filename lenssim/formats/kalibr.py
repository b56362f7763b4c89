"""A hand-held calibration dataset as a Kalibr-like folder (``kalibr/`` of ``lenssim calib make``
with ``[calib.motion] handheld = true``), laid out as ``kalibr_bagcreater --folder`` reads it:

- ``cam0/<timestamp_ns>.png``  each view's PNG (a copy of ``images/NNNN.png``);
- ``imu0.csv``                 ``timestamp [ns], omega_x..z [rad/s], alpha_x..z [m/s^2]``;
- ``camchain.yaml``            cam0: pinhole intrinsics, radtan / equidistant distortion, resolution,
                               T_cam_imu (identity), timeshift_cam_imu (0), line_delay (s);
- ``imu.yaml``                 Kalibr's IMU description (rostopic, update_rate, nominal noise);
- ``target.yaml``              Kalibr's checkerboard / circlegrid description;
- ``views.csv``                view index, dataset image, Kalibr image, timestamp and times;
- ``README.txt``               what each file holds (:func:`readme_text`).

Timestamps: ``timestamp_ns = EPOCH_NS + round(t · 1e9)`` for a time t (s) of the dataset
(:data:`EPOCH_NS` = 1 s: kalibr_bagcreater splits a name into seconds and nanoseconds at the
ninth digit from the right, so every name needs ten digits). A camera timestamp is the
mid-exposure of the view's first readout line (row 0 for top_to_bottom): Kalibr's rolling-shutter
model times image row y at timestamp + y · line_delay.

YAML is written by hand in the subset PyYAML reads as Kalibr expects: floats always with a
decimal point (PyYAML's YAML 1.1 reads ``1e-05`` as a string), integers as integers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lenssim.base.atomic import write_bytes, write_text

#: Added to every timestamp (ns): 1 s, so that each name has the ten digits kalibr_bagcreater needs.
EPOCH_NS = 1_000_000_000
IMU_HEADER = (
    "timestamp [ns]",
    "omega_x [rad/s]",
    "omega_y [rad/s]",
    "omega_z [rad/s]",
    "alpha_x [m/s^2]",
    "alpha_y [m/s^2]",
    "alpha_z [m/s^2]",
)
#: imu.yaml's noise figures: Kalibr needs positive ones; the data are noise-free (set your IMU's).
NOMINAL_NOISE = {
    "accelerometer_noise_density": 1.0e-3,
    "accelerometer_random_walk": 1.0e-4,
    "gyroscope_noise_density": 1.0e-4,
    "gyroscope_random_walk": 1.0e-5,
}


class KalibrUnsupported(ValueError):
    """A part of the dataset no Kalibr description holds; the message says which."""


def timestamp_ns(t_s: float) -> int:
    """:data:`EPOCH_NS` + t in whole nanoseconds (rounded; t ≥ 0 s)."""
    return EPOCH_NS + int(round(float(t_s) * 1e9))


def yaml_number(x) -> str:
    """A number as PyYAML (YAML 1.1) reads it back: ints as ints, floats with a decimal point
    (``3.0e-05``, not ``3e-05``, which PyYAML reads as a string), ``.inf``/``.nan``."""
    if isinstance(x, (bool, np.bool_)):
        raise TypeError("a bool is no number")
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if math.isnan(x):
        return ".nan"
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    text = repr(x)
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    if exponent and exponent[0] not in "+-":
        exponent = "+" + exponent
    return mantissa + ("e" + exponent if exponent else "")


def _yaml_value(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    return yaml_number(v)


def _yaml_block(entries: dict, indent: str = "") -> list[str]:
    """``key: value`` lines; a dict value nests; a 2-D list is written one row per line."""
    lines = []
    for key, v in entries.items():
        if isinstance(v, dict):
            lines.append(f"{indent}{key}:")
            lines += _yaml_block(v, indent + "  ")
        elif isinstance(v, (list, np.ndarray)) and len(v) and isinstance(v[0], (list, np.ndarray)):
            lines.append(f"{indent}{key}:")
            lines += [f"{indent}- {_yaml_value(row)}" for row in v]
        else:
            lines.append(f"{indent}{key}: {_yaml_value(v)}")
    return lines


def kalibr_distortion(cam: dict) -> tuple[str, list[float]]:
    """(Kalibr distortion_model, distortion_coeffs) of a dataset camera (``dataset.json``'s
    ``cameras[j]``): OpenCV's k1, k2, p1, p2 → ``radtan`` (no lens: zeros), cv2.fisheye's
    k1..k4 → ``equidistant`` (the same Kannala–Brandt polynomial). Raises
    :class:`KalibrUnsupported` for what neither holds (k3..k6, thin prism, Lensfun models, skew)."""
    K = np.asarray(cam["K"], np.float64)
    if abs(K[0, 1]) > 0:
        raise KalibrUnsupported(f"skew K[0,1] = {K[0, 1]:g} px (Kalibr's pinhole has none)")
    dist = cam.get("distortion") or {}
    model = dist.get("model", "none")
    coeffs = [float(c) for c in (dist.get("dist_coeffs") or [])]
    if model == "fisheye":
        return "equidistant", (coeffs + [0.0] * 4)[:4]
    if model not in ("opencv", "none"):
        raise KalibrUnsupported(f"distortion model {model!r} (Kalibr: radtan, equidistant, fov, none)")
    c = (coeffs + [0.0] * 12)[:12]
    if any(c[4:]):
        raise KalibrUnsupported(
            "distortion coefficients beyond k1, k2, p1, p2 (k3..k6, s1..s4: Kalibr's radtan has four)"
        )
    return "radtan", c[:4]


def camchain(cam: dict, shutter: dict) -> dict:
    """camchain.yaml's ``cam0`` entry of a dataset camera and its shutter truth
    (:meth:`lenssim.motion.shutter.Shutter.truth`)."""
    K = np.asarray(cam["K"], np.float64)
    model, coeffs = kalibr_distortion(cam)
    W, H = cam["image_size"]
    return {
        "camera_model": "pinhole",
        "intrinsics": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]],
        "distortion_model": model,
        "distortion_coeffs": coeffs,
        "resolution": [int(W), int(H)],
        "rostopic": "/cam0/image_raw",
        "cam_overlaps": [],
        "T_cam_imu": np.eye(4).tolist(),
        "timeshift_cam_imu": 0.0,
        "line_delay": float(shutter["line_delay_s"]),
        "shutter": str(shutter["type"]),
        "readout_direction": str(shutter["direction"]),
        "exposure_s": float(shutter["exposure_s"]),
    }


def target_description(target: dict) -> dict:
    """target.yaml of a dataset's target truth: a checkerboard (inner corners) or a symmetric
    circle grid. Raises :class:`KalibrUnsupported` for the others (Kalibr has no ChArUco; its
    asymmetric grid is not OpenCV's) and for grids under 3 × 3 (Kalibr's minimum)."""
    kind = target["type"]
    cols, rows = int(target["grid"]["cols"]), int(target["grid"]["rows"])
    if kind not in ("checkerboard", "circles"):
        raise KalibrUnsupported(f"a {kind} target (Kalibr's targets: checkerboard, circlegrid, aprilgrid)")
    if min(cols, rows) < 3:
        raise KalibrUnsupported(f"a {cols}×{rows} grid (Kalibr needs at least 3×3)")
    s = float(target["square_size_m"])
    if kind == "checkerboard":
        return {
            "target_type": "checkerboard",
            "targetCols": cols,
            "targetRows": rows,
            "rowSpacingMeters": s,
            "colSpacingMeters": s,
        }
    return {
        "target_type": "circlegrid",
        "targetCols": cols,
        "targetRows": rows,
        "spacingMeters": s,
        "asymmetricGrid": False,
    }


def imu_description(rate_hz: float) -> dict:
    return {"rostopic": "/imu0", "update_rate": float(rate_hz), **NOMINAL_NOISE}


def write_kalibr(folder, data: dict, imu: dict, dataset_dir) -> dict:
    """Write the Kalibr-like folder of a hand-held dataset ``data`` (``dataset.json``'s dict, one
    camera, every view with its ``time`` block), ``imu`` (:func:`lenssim.motion.handheld.imu_samples`)
    and the dataset folder holding the images; returns what was written ({file: "written" | "not
    written: why"}), also listed in README.txt."""
    folder, dataset_dir = Path(folder), Path(dataset_dir)
    cam = data["cameras"][0]
    motion = data["motion"]
    written = {}
    view_rows = ["view,dataset_image,kalibr_image,timestamp_ns,t_first_line_mid_s,t_reference_s,t_open_s"]
    for v in cam["views"]:
        ts = v["time"]["timestamp_ns"]
        name = f"cam0/{ts}.png"
        write_bytes(folder / name, (dataset_dir / v["image"]).read_bytes())
        view_rows.append(
            f"{v['index']},{v['image']},{name},{ts},{v['time']['first_line_mid_s']!r},"
            f"{v['time']['reference_time_s']!r},{v['time']['open_s']!r}"
        )
    write_text(folder / "views.csv", "\n".join(view_rows) + "\n")
    written["cam0/"] = "written"
    written["views.csv"] = "written"
    rows = [",".join(IMU_HEADER)]
    for t, w, a in zip(imu["times_s"], imu["gyro_rad_s"], imu["accel_m_s2"], strict=True):
        rows.append(",".join([str(timestamp_ns(t))] + [repr(float(x)) for x in (*w, *a)]))
    write_text(folder / "imu0.csv", "\n".join(rows) + "\n")
    written["imu0.csv"] = "written"
    write_text(folder / "imu.yaml", "\n".join(_yaml_block(imu_description(motion["imu_rate_hz"]))) + "\n")
    written["imu.yaml"] = "written"
    try:
        chain = {"cam0": camchain(cam, motion["shutter"])}
        write_text(
            folder / "camchain.yaml",
            "# lenssim truth: cam0 as Kalibr's camchain; line_delay, shutter, "
            "readout_direction and exposure_s are lenssim's additions (s)\n" + "\n".join(_yaml_block(chain)) + "\n",
        )
        written["camchain.yaml"] = "written"
    except KalibrUnsupported as why:
        written["camchain.yaml"] = f"not written: {why}"
    try:
        tgt = target_description(data["target"])
        note = (
            ""
            if data["target"].get("flat", True)
            else "# the rendered board is not flat (bend_m, wave_m in dataset.json); Kalibr's targets are flat\n"
        )
        write_text(folder / "target.yaml", note + "\n".join(_yaml_block(tgt)) + "\n")
        written["target.yaml"] = "written"
    except KalibrUnsupported as why:
        written["target.yaml"] = f"not written: {why}"
    write_text(folder / "README.txt", readme_text(data, imu, written))
    return written


def readme_text(data: dict, imu: dict, written: dict) -> str:
    motion = data["motion"]
    shutter = motion["shutter"]
    views = data["cameras"][0]["views"]
    g = motion["gravity_m_s2"]
    status = "\n".join(f"  {name:15s}{state}" for name, state in written.items())
    delay = f", line delay {shutter['line_delay_s'] * 1e6:g} us" if shutter["type"] == "rolling" else ""
    return f"""lenssim calib make: a hand-held calibration dataset in a Kalibr-like layout
=============================================================================

{len(views)} views at {motion["fps"]:g} views/s along one trajectory, {len(imu["times_s"])} IMU samples at \
{motion["imu_rate_hz"]:g} Hz, {shutter["type"]} shutter{delay}, \
exposure {shutter["exposure_s"] * 1e3:g} ms. Everything is exact truth, without noise.

Files
{status}

cam0/<timestamp_ns>.png  the rendered views (copies of ../images/NNNN.png, RGB 8-bit sRGB; Kalibr reads
    them as grey). timestamp_ns = 1000000000 + round(t * 1e9), t the view's first readout line's
    mid-exposure in s from the dataset's t = 0 (+1 s so that kalibr_bagcreater, which splits a name
    into seconds and nanoseconds at its ninth digit from the right, finds ten digits). Kalibr's
    rolling-shutter model times row y at timestamp + y * line_delay, as lenssim rendered it
    (readout {shutter["direction"]}; Kalibr's model reads rows top to bottom).
imu0.csv  one header line, then timestamp [ns], omega_x, omega_y, omega_z [rad/s] (the gyroscope:
    the camera's angular velocity in its own frame), alpha_x, alpha_y, alpha_z [m/s^2] (the
    accelerometer: the specific force R^T (a - g), a the camera centre's acceleration, g =
    [{g[0]:g}, {g[1]:g}, {g[2]:g}] m/s^2 gravity in the world frame = the target frame: x along the
    board's columns, y down its rows, z into the board; the default g puts the board face up).
    The IMU sits at the camera centre with the camera's axes (OpenCV: x right, y down, z forward):
    T_cam_imu = identity, no time shift. Samples at i / rate from the trajectory's exact spline
    derivatives (../trajectory.csv read as camera.motion.file with interpolation = "cubic").
camchain.yaml  cam0: camera_model pinhole, intrinsics [fu, fv, pu, pv] (OpenCV pixel convention:
    the top-left pixel's centre at (0, 0)), distortion_model radtan [k1, k2, r1, r2] (= OpenCV k1,
    k2, p1, p2) or equidistant [k1..k4] (= cv2.fisheye), resolution, rostopic, T_cam_imu, timeshift_cam_imu;
    plus line_delay (s; what kalibr_calibrate_rs_cameras estimates), shutter, readout_direction and
    exposure_s, which Kalibr's readers ignore. Input to kalibr_calibrate_imu_camera --cams, and the
    truth its camchain-imucam result should match (T_cam_imu, timeshift_cam_imu).
imu.yaml  Kalibr's IMU description (--imu): rostopic /imu0, update_rate; the noise figures are
    nominal (Kalibr needs positive ones; the data are noise-free).
target.yaml  Kalibr's target description (--target): checkerboard (targetCols x targetRows inner
    corners, row/col spacing in m) or circlegrid. Kalibr numbers corners its own way; the truth's
    object points in ../dataset.json follow OpenCV's order.
views.csv  view index, dataset image, Kalibr image, timestamp_ns, and the view's times in s (first
    line's mid-exposure, reference time = the truth pose's, shutter opening).

Truth in ../dataset.json: per view R, t (target -> camera at the reference time), image_points
(where each corner is in the image: for a rolling shutter the solution of v = proj(X, pose(t(v))),
lenssim.project), image_points_instant (the instant projection at the reference pose), time;
../images/NNNN.json: each view's per-line poses and IMU rates (its exposure entry).

With Kalibr (ROS):
  kalibr_bagcreater --folder kalibr/ --output-bag calib.bag      (topics /cam0/image_raw, /imu0)
  kalibr_calibrate_cameras --bag calib.bag --topics /cam0/image_raw --models pinhole-radtan --target kalibr/target.yaml
  kalibr_calibrate_rs_cameras --bag calib.bag --topic /cam0/image_raw --model pinhole-radtan-rs \\
      --target kalibr/target.yaml --frame-rate {max(1, round(motion["fps"]))} --inverse-feature-variance 1
  kalibr_calibrate_imu_camera --bag calib.bag --cams kalibr/camchain.yaml --imu kalibr/imu.yaml \\
      --target kalibr/target.yaml
"""
