"""``lenssim calib FILE.toml -o DIR``: render a calibration dataset; ``lenssim calib verify DIR``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lenssim.commands import flags
from lenssim.errors import UserError


def _floats(text, n, flag):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"{flag}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise UserError(f"{flag}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calib", help="render a synthetic calibration dataset (or: calib verify DIR)",
        description="Render a calibration dataset from FILE (a scene file with an optional [calib] table): "
                    "images/NNNN.png (+ .exr, .json), dataset.json (exact truth), dataset.yml (cv2.FileStorage), "
                    "colmap/ (cameras.txt, images.txt, points3D.txt). "
                    "`lenssim calib verify DIR` checks a dataset with OpenCV.")
    p.add_argument("file", help="calibration scene file (TOML), or 'verify'")
    p.add_argument("dir", nargs="?", help="(verify) the dataset folder")
    p.add_argument("-o", "--output", metavar="DIR", type=flags.output_path,
                   help="dataset folder (default: renders/<name>)")
    p.add_argument("--views", type=int, help="number of views (default: calib.views or 20)")
    p.add_argument("--seed", type=int, help="pose-sampling seed (default: calib.seed or 0)")
    p.add_argument("--spp", type=int, help="samples per pixel (overrides render.spp)")
    p.add_argument("--target", choices=("checkerboard", "circles", "acircles", "charuco"), help="target type")
    p.add_argument("--grid", metavar="COLS,ROWS", help="inner corners / circles / charuco squares")
    p.add_argument("--square-mm", type=float, help="square size / circle spacing (mm)")
    p.add_argument("--bend-mm", type=float, help="non-flat target: parabolic bow amplitude (mm)")
    p.add_argument("--wave-mm", type=float, help="non-flat target: waviness amplitude (mm)")
    p.add_argument("--max-tilt", type=float, help="tilt bound about both board axes (deg, default 45)")
    p.add_argument("--distance", metavar="NEAR,FAR", help="camera–board distance range (m)")
    p.add_argument("--margin-px", type=float, help="free pixels around the target (default 20)")
    p.add_argument("--partial", type=float, help="fraction of views with the target partly outside (0..1)")
    p.add_argument("--no-exr", action="store_true", help="do not keep the linear EXR images")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key (repeatable)")
    p.add_argument("--dist-model", default="auto", choices=("auto", "k1k2", "k3", "rational"),
                   help="(verify) distortion model fitted by calibrateCamera")
    p.add_argument("--json", action="store_true", help="(verify) print the report as JSON")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=run)


#: Flags (argparse dest → flag) that only apply to rendering a dataset, and only to verify.
DATASET_FLAGS = {"output": "-o", "views": "--views", "seed": "--seed", "spp": "--spp", "target": "--target",
                 "grid": "--grid", "square_mm": "--square-mm", "bend_mm": "--bend-mm", "wave_mm": "--wave-mm",
                 "max_tilt": "--max-tilt", "distance": "--distance", "margin_px": "--margin-px",
                 "partial": "--partial", "no_exr": "--no-exr", "overrides": "--set"}
VERIFY_FLAGS = {"json": "--json"}


def _refuse_flags(args, flags: dict, mode: str) -> None:
    for dest, flag in flags.items():
        value = getattr(args, dest)
        if value is not None and value is not False and value != []:  # (--views 0 is given)
            raise UserError(f"{flag}: does not apply to {mode}")
    if mode != "calib verify" and args.dist_model != "auto":
        raise UserError(f"--dist-model: does not apply to {mode} (only to calib verify)")


def run(args: argparse.Namespace) -> int:
    if args.file == "verify":
        if not args.dir:
            raise UserError("calib verify: give the dataset folder: lenssim calib verify DIR")
        _refuse_flags(args, DATASET_FLAGS, "calib verify")
        from lenssim.calib import verify

        rep = verify.verify(args.dir, dist_model=args.dist_model)
        print(json.dumps(rep, indent=1) if args.json else verify.format_report(rep))
        return 0
    if args.dir:
        raise UserError(f"calib: unexpected argument {args.dir!r} after {args.file!r} (a dataset is rendered "
                        "from one FILE; to check one: lenssim calib verify DIR)")
    _refuse_flags(args, VERIFY_FLAGS, "rendering a dataset")
    from lenssim.calib import dataset
    from lenssim.commands import flags

    flags.spp(args.spp)

    target = {"type": args.target, "square_mm": args.square_mm, "bend_mm": args.bend_mm, "wave_mm": args.wave_mm}
    if args.grid:
        c, r = _floats(args.grid, 2, "--grid")
        target.update(cols=c, rows=r)  # whole numbers, checked with the [calib.target] schema
    poses = {"max_tilt_deg": args.max_tilt, "margin_px": args.margin_px, "partial_fraction": args.partial,
             "distance_m": _floats(args.distance, 2, "--distance") if args.distance else None}
    out = Path(args.output) if args.output else Path("renders") / Path(args.file).stem
    stream = open("/dev/null", "w") if args.quiet else sys.stderr
    data = dataset.build(args.file, out, views=args.views, seed=args.seed, target_overrides=target,
                         pose_overrides=poses, scene_overrides=args.overrides, spp=args.spp,
                         exr=False if args.no_exr else None, stream=stream)
    t = data["timing"]
    print(f"calib: {len(data['cameras'])} camera(s) × {data['source']['views']} views into {out}: "
          f"{t['per_view_s']:.2f} s per view, {t['total_s']:.1f} s in all; "
          f"coverage {100 * data['coverage']['covered_fraction']:.0f} % of image cells")
    if data["exports"]["colmap"] != "colmap/":
        print(f"calib: colmap/ {data['exports']['colmap']}", file=sys.stderr)
    return 0
