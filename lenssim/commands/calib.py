"""``lenssim calib``: calibration datasets.

lenssim calib make FILE.toml [-o DIR] ...   render a dataset (images, dataset.json/.yml, colmap/)
lenssim calib verify DIR [--json]           detect, calibrate (OpenCV; a wide-angle lens in its own model
                                            family, with OpenCV and lenssim's least squares) vs the truth
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lenssim.base.errors import UserError
from lenssim.commands import flags


def _floats(text, n, flag):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"{flag}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UserError(f"{flag}: expected {n} comma-separated numbers, got {text!r}")
    return vals


#: lenssim.calib.wide_calibrate.MODELS' names, written out: the parser is built without importing the
#: calibration (commands/__init__.py); tests/calib/test_wide_calibration.py checks they agree.
WIDE_FIT_MODELS = (
    "double_sphere",
    "eucm",
    "ucm",
    "omni",
    "fov",
    "fisheye",
    "equidistant",
    "equisolid",
    "stereographic",
    "orthographic_fisheye",
)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calib",
        help="calibration datasets: render one (make) or check one with OpenCV (verify)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    calib_sub = p.add_subparsers(dest="calib_command", metavar="SUBCOMMAND")
    calib_sub.required = True

    m = calib_sub.add_parser(
        "make",
        help="render a synthetic calibration dataset from a calibration file",
        description="Render a calibration dataset from FILE (a scene file with an optional [calib] table): "
        "images/NNNN.png (+ .exr, .json), dataset.json (exact truth), dataset.yml (cv2.FileStorage), "
        "colmap/ (cameras.txt, images.txt, points3D.txt); with [calib.motion] handheld = true (and a "
        "[camera.shutter]) the views lie along one hand-held trajectory (trajectory.csv), rendered with "
        "their shutter's per-line times, plus kalibr/ (cam0/<timestamp_ns>.png, imu0.csv, camchain.yaml, "
        "imu.yaml, target.yaml, README.txt: for kalibr_bagcreater --folder). Flags override the [calib] "
        "table.",
    )
    m.add_argument("file", metavar="FILE", help="calibration scene file (TOML)")
    m.add_argument(
        "-o", "--output", metavar="DIR", type=flags.output_path, help="dataset folder (default: renders/<FILE's stem>)"
    )
    m.add_argument("--views", type=int, help="number of views (default: calib.views or 20)")
    m.add_argument("--seed", type=int, help="pose-sampling seed (default: calib.seed or 0)")
    m.add_argument("--spp", type=int, help="samples per pixel (overrides render.spp)")
    m.add_argument("--target", choices=("checkerboard", "circles", "acircles", "charuco"), help="target type")
    m.add_argument(
        "--pattern-size",
        metavar="COLS,ROWS",
        help="inner corners / circles / charuco squares across and down (calib.target.cols, rows)",
    )
    m.add_argument("--square-mm", type=float, help="square size / circle spacing (mm)")
    m.add_argument("--bend-mm", type=float, help="non-flat target: parabolic bow amplitude (mm)")
    m.add_argument("--wave-mm", type=float, help="non-flat target: waviness amplitude (mm)")
    m.add_argument("--max-tilt-deg", type=float, help="tilt bound about both board axes (degrees, default 45)")
    m.add_argument("--distance-m", metavar="NEAR,FAR", help="camera–board distance range (m)")
    m.add_argument("--margin-px", type=float, help="free pixels around the target (default 20)")
    m.add_argument("--partial", type=float, help="fraction of views with the target partly outside (0..1)")
    m.add_argument("--no-exr", action="store_true", help="do not keep the linear EXR images")
    m.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key (repeatable)",
    )
    flags.add_exports(m, bop=False)
    m.add_argument("--quiet", action="store_true", help="print only the summary")
    m.set_defaults(func=run_make)

    v = calib_sub.add_parser(
        "verify",
        help="check a dataset with OpenCV: detections, calibrateCamera vs the truth",
        description="Detect the target in every image of DIR, compare the detections with dataset.json, run "
        "cv2.calibrateCamera (and stereoCalibrate for a rig) and print truth vs estimate "
        "(needs opencv-python-headless). A wide-angle lens is fitted in its own model family: fisheye "
        "with cv2.fisheye.calibrate, omni and ucm with cv2.omnidir.calibrate, and every wide model "
        "(double_sphere, eucm, ucm, omni, fov, fisheye, equidistant, ...) with lenssim's own least "
        "squares; each fit's truth vs estimate per parameter and RMS reprojection error.",
    )
    v.add_argument("dir", metavar="DIR", help="the dataset folder (written by lenssim calib make)")
    v.add_argument(
        "--dist-model",
        default="auto",
        choices=("auto", "k1k2", "k3", "rational", *WIDE_FIT_MODELS),
        help="distortion model fitted: k1k2, k3, rational (cv2.calibrateCamera) or a wide-angle model "
        "(default auto: the truth's family)",
    )
    v.add_argument(
        "--points",
        choices=("auto", "detected", "truth"),
        help="the points the fits use: detected (the detector's only), truth (dataset.json's image_points), "
        "auto (detected, and the truth's in a view where detection fails); default: detected for a "
        "pinhole-type lens, auto for a wide-angle one",
    )
    v.add_argument(
        "--detect-on",
        default="png",
        choices=("png", "exr"),
        help="detect in the sRGB PNG (default) or in the linear EXR (G, stretched to 8 bit: less "
        "corner bias from 64 spp on)",
    )
    v.add_argument(
        "--refine",
        default="saddle",
        choices=("saddle", "none"),
        help="checkerboard corners: refine findChessboardCornersSB's to the saddle points of the "
        "smoothed linear image (default; the PNG decoded from sRGB, or the EXR), or none",
    )
    v.add_argument("--json", action="store_true", help="print the report as machine-readable JSON on stdout")
    v.add_argument(
        "--detections",
        metavar="FILE.json",
        type=flags.output_path,
        help="also write the points each view's fits used (world points and detected pixels), "
        "the corners lenssim fit --corners takes",
    )
    v.set_defaults(func=run_verify)


def run_verify(args: argparse.Namespace) -> int:
    from lenssim.calib import verify

    rep = verify.verify(
        args.dir,
        dist_model=args.dist_model,
        detect_on=args.detect_on,
        refine=args.refine,
        points=args.points,
        detections=args.detections is not None,
    )
    if args.detections is not None:
        from lenssim.base.jsonfile import write_json

        path = Path(args.detections)
        if not path.parent.is_dir():
            raise UserError(f"--detections: {path.parent}: no such folder")
        write_json(path, rep.pop("detections"))
    print(json.dumps(rep, indent=1) if args.json else verify.format_report(rep))
    return 0


def _default_output(file: str) -> Path:
    """``renders/<FILE's stem>``, the dataset folder without ``-o``: the stem must be a plain file
    stem (the rule of :func:`lenssim.base.names.check_file_stem`), as a batch's sweep file's."""
    from lenssim.base.names import file_stem_problem

    problem = file_stem_problem(Path(file).stem)
    if problem:
        raise UserError(f"{file}: the file's stem names the default output folder and {problem}; pass -o DIR")
    return Path("renders") / Path(file).stem


def run_make(args: argparse.Namespace) -> int:
    from lenssim.calib import dataset

    flags.spp(args.spp)
    target = {"type": args.target, "square_mm": args.square_mm, "bend_mm": args.bend_mm, "wave_mm": args.wave_mm}
    if args.pattern_size:
        c, r = _floats(args.pattern_size, 2, "--pattern-size")
        target.update(cols=c, rows=r)  # whole numbers, checked with the [calib.target] schema
    poses = {
        "max_tilt_deg": args.max_tilt_deg,
        "margin_px": args.margin_px,
        "partial_fraction": args.partial,
        "distance_m": _floats(args.distance_m, 2, "--distance-m") if args.distance_m else None,
    }
    out = Path(args.output) if args.output else _default_output(args.file)
    scene_overrides = list(args.overrides)
    if flags.export_planes(args):
        from lenssim.commands import exports

        scene_overrides += exports.calib_planes_override(args, args.file, args.overrides)
    stream = open("/dev/null", "w") if args.quiet else sys.stderr
    data = dataset.build(
        args.file,
        out,
        views=args.views,
        seed=args.seed,
        target_overrides=target,
        pose_overrides=poses,
        scene_overrides=scene_overrides,
        spp=args.spp,
        exr=False if args.no_exr else None,
        stream=stream,
    )
    if flags.export_planes(args):
        from lenssim.commands import exports

        exports.write_calib_exports(args, out, data, name=Path(args.file).stem)
    t = data["timing"]
    print(
        f"calib: {len(data['cameras'])} camera(s) × {data['source']['views']} views into {out}: "
        f"{t['per_view_s']:.2f} s per view, {t['total_s']:.1f} s in all; "
        f"coverage {100 * data['coverage']['covered_fraction']:.0f} % of image cells"
    )
    if data["exports"]["colmap"] != "colmap/":
        print(f"calib: colmap/ {data['exports']['colmap']}", file=sys.stderr)
    for name, state in (data["exports"].get("kalibr") or {}).get("files", {}).items():
        if state != "written":
            print(f"calib: kalibr/{name} {state}", file=sys.stderr)
    return 0
