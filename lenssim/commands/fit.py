"""``lenssim fit SCENE --target IMAGE.exr --params KEYS``: fit the camera's intrinsics, OpenCV
distortion, vignetting, pose, focus and sensor to a target image (:func:`lenssim.frame.fit.fit`).
The target is a linear EXR, or for a scene with a [sensor] its raw DN (the ``_raw.png`` or
``_raw.tiff`` that ``lenssim render`` writes: value = DN).

Writes into DIR (default ``renders/<scene name>_fit``): ``fitted.toml`` (a sweep file of one
frame: the scene, relative to DIR, with the start's overrides and the fitted values under
``[set]``, a fitted pose as the scene's own kind of pose; ``lenssim batch DIR/fitted.toml``
renders it), ``fit.json`` (start, fitted, the RMS
residual, the steps), ``convergence.csv`` (per step: the level's block size, the loss per value,
λ) and its plot ``convergence.png`` (not with ``--no-plot``), and ``before.png``, ``after.png``,
``residual.png`` (|after − target|, ×4) previews.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from lenssim.base.errors import UserError
from lenssim.commands import flags


def add_parser(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit the camera's intrinsics, distortion, vignetting, pose and focus to a target image",
        description="Fit --params of SCENE (the intrinsics camera.fx_px, camera.fy_px, "
        "camera.principal_point_px, the OpenCV or fisheye coefficients lens.distortion.k1 ..., the "
        "Lensfun pa vignetting lens.vignetting.optical.k1 ... k3, the pose camera.pose, a thin lens's "
        "camera.focus_distance_m and camera.f_number, with a [sensor] sensor.gain_dn_per_e, "
        "sensor.black_level_dn and sensor.exposure_ms) so that its frame "
        "(the lens stage's radiance; with a [sensor] its expected raw DN) matches --target: a linear EXR, "
        "or the raw PNG/TIFF of a sensor's frame. Levenberg-Marquardt on the image "
        "residual, the scene's ideal render held, coarse to fine. Writes fitted.toml (a one-frame sweep "
        "file of the fitted scene), fit.json, convergence.csv and .png and before/after/residual previews into DIR.",
        epilog="example:\n  lenssim fit scenes/checkerboard.toml --target photo.exr "
        "--params camera.fx_px,lens.distortion.k1 --init lens.distortion.model=opencv",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", help="the scene file (its camera and lens are the start)")
    p.add_argument(
        "--target",
        required=True,
        metavar="IMAGE",
        help="the image to match: a linear EXR (RGB or Y); with a [sensor], a raw PNG/TIFF (value = DN)",
    )
    p.add_argument(
        "--params", required=True, metavar="KEYS", help="comma-separated scene keys to fit (lenssim.frame.grad)"
    )
    p.add_argument("--init", action="append", default=[], metavar="KEY=VALUE", help="start value of a key (repeatable)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="scene override (repeatable)"
    )
    p.add_argument(
        "-o", "--output", metavar="DIR", type=flags.output_path, help="output folder (default renders/<scene name>_fit)"
    )
    p.add_argument(
        "--loss",
        choices=("l2", "l1", "ssim"),
        default="l2",
        help="the image loss: l2 (squared differences), l1 (absolute: robust to what the scene lacks) or "
        "ssim (1 - the mean SSIM: robust to the target's brightness and contrast)",
    )
    p.add_argument("--iters", type=int, default=None, metavar="N", help="at most N steps per coarse-to-fine level")
    p.add_argument(
        "--corners",
        metavar="FILE.json",
        help="add the reprojection error of detected corners: a file with points_world_m and pixels, or "
        "the --detections file of lenssim calib verify (with --corners-view)",
    )
    p.add_argument(
        "--corners-view",
        type=int,
        metavar="N",
        help="the view (its index) of a --detections file whose corners to use",
    )
    p.add_argument("--no-plot", action="store_true", help="do not write convergence.png (no matplotlib needed)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=run)


def _target(path: str, raw: bool = False):
    """The target's (H, W, C) float32 planes: an EXR's RGB, or its Y; with ``raw`` (a scene with a
    [sensor]) also a raw PNG or TIFF's DN."""
    import numpy as np

    from lenssim.base.exr import read_exr

    flags.scene_file(path)
    suffix = Path(path).suffix.lower()
    if raw and suffix in (".png", ".tif", ".tiff"):
        from lenssim.base.raw import read_raw

        dn = np.asarray(read_raw(path), np.float32)
        return dn if dn.ndim == 3 else dn[..., None]
    if suffix != ".exr":
        also = " or, with a [sensor], a raw PNG/TIFF" if not raw else " or a raw PNG/TIFF"
        raise UserError(f"--target: {path}: must be a linear EXR{also} (a JPEG is gamma-encoded)")
    try:
        channels, _ = read_exr(path)
    except Exception as exc:  # OpenEXR's own message says what is wrong with the file
        raise UserError(f"--target: {path}: not a readable EXR ({exc})") from None
    if "RGB" in channels:
        return np.asarray(channels["RGB"], np.float32)
    if "Y" in channels:
        return np.asarray(channels["Y"], np.float32)[..., None]
    raise UserError(f"--target: {path}: has no RGB or Y channels (it has {', '.join(sorted(channels))})")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import lenssim
    from lenssim.base.atomic import file_set, write_text
    from lenssim.base.jsonfile import write_json
    from lenssim.base.outdir import prepared
    from lenssim.base.png import write_png
    from lenssim.base.schema import parse_set_items
    from lenssim.base.srgb import preview_8bit
    from lenssim.frame.corners import read_corners
    from lenssim.frame.fit import STEPS_PER_LEVEL, fit
    from lenssim.frame.fit_plot import check_plot_available, plot_convergence
    from lenssim.frame.grad import names_for, scene_keys

    flags.scene_file(args.scene)
    flags.iterations(args.iters)
    if not args.no_plot:
        check_plot_available()
    names = [n.strip() for n in args.params.split(",") if n.strip()]
    overrides = [*args.overrides, *args.init]
    scene = lenssim.load(args.scene, overrides)
    target = _target(args.target, raw=scene.sensor is not None)
    try:
        names_for(scene, names)
    except ValueError as exc:
        raise UserError(f"--params: {str(exc).removeprefix('grad: ')}") from None
    corners = read_corners(args.corners, args.corners_view) if args.corners else None
    if corners is None and args.corners_view is not None:
        raise UserError("--corners-view: needs --corners")
    out = Path(args.output) if args.output else Path("renders") / f"{scene.name}_fit"
    with prepared(out):
        try:
            result = fit(scene, target, names, args.iters or STEPS_PER_LEVEL, args.loss, corners)
        except ValueError as exc:
            where = "--corners" if str(exc).startswith("corners") else "--target"
            raise UserError(f"{where}: {str(exc).removeprefix('grad: ')}") from None
        fixed = parse_set_items(overrides)
        fixed.update(scene_keys(scene, result.values))
        lines = [
            "# lenssim fit: the scene with the fitted values (lenssim batch fitted.toml renders it)",
            f'scene = "{Path(os.path.relpath(Path(args.scene).resolve(), out.resolve())).as_posix()}"',
            'name = "fitted"',
            "[set]",
            *(f'"{key}" = {_toml(value)}' for key, value in fixed.items()),
        ]
        rows = ["step,block_px,loss_per_value,lambda"] + [
            f"{i},{block},{loss:.9g},{lam:.3g}" for i, (block, loss, lam) in enumerate(result.history, 1)
        ]
        with file_set():
            write_text(out / "fitted.toml", "\n".join(lines) + "\n")
            write_text(out / "convergence.csv", "\n".join(rows) + "\n")
            if not args.no_plot:
                plot_convergence(result.history, out / "convergence.png")
            scale = 1.0 if scene.sensor is None else 1.0 / scene.sensor.dn_max  # DN shown as a fraction of the top code
            write_png(out / "before.png", preview_8bit(scale * result.before))
            write_png(out / "after.png", preview_8bit(scale * result.after))
            write_png(out / "residual.png", preview_8bit(4.0 * scale * np.abs(result.after - target)))
            write_json(
                out / "fit.json",
                {"start": result.start, "fitted": result.values, "rms": result.rms, "steps": len(result.history)},
            )
    if not args.quiet:
        for name in result.values:
            print(f"fit: {name} {result.start[name]:.6g} -> {result.values[name]:.6g}")
        print(f"fit: RMS residual {result.rms:.4g}; files in {out}")
    return 0


def _toml(value) -> str:
    """A TOML value of a scene key's value (numbers, strings, booleans and lists of them: JSON's
    spelling of each is TOML's)."""
    import json

    return json.dumps(value)
