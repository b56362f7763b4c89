"""Checks of command-line values that several commands share: each raises a one-line
:class:`~lenssim.base.errors.UserError` naming the flag (exit status 2), before anything is rendered
or written. The ranges are those of the scene keys the flags set (``render.spp``,
``render.seed``) or practical bounds (workers)."""

from __future__ import annotations

import argparse
from pathlib import Path

from lenssim.base.checks import positive  # noqa: F401 (the commands' flags.positive)
from lenssim.base.errors import UserError

#: Most worker processes a command starts: each holds a loaded Mitsuba scene (~0.2-1 GB).
MAX_WORKERS = 256
MAX_SPP = 1 << 20  # render.spp
MAX_SEED = 2**31 - 1  # render.seed
MAX_ITERS = 1000  # lenssim fit --iters: steps per level


def _in_range(value, lo, hi, flag: str, what: str = "") -> None:
    if value is not None and not lo <= value <= hi:
        raise UserError(f"{flag}: must be {what}{lo}..{hi} (got {value})")


def workers(value: int, flag: str = "--workers") -> int:
    _in_range(value, 1, MAX_WORKERS, flag)
    return value


def spp(value: int | None, flag: str = "--spp") -> int | None:
    _in_range(value, 1, MAX_SPP, f"{flag} (render.spp)")
    return value


def seed(value: int | None, flag: str = "--seed") -> int | None:
    _in_range(value, 0, MAX_SEED, f"{flag} (render.seed)")
    return value


def iterations(value: int | None, flag: str = "--iters") -> int | None:
    _in_range(value, 1, MAX_ITERS, flag)
    return value


def output_path(text: str) -> str:
    """argparse ``type`` of ``-o`` and the other output paths: the path, refused when it is empty
    (``-o "$OUT"`` with OUT unset would otherwise write into the default folder, or, as ``Path("")``
    is ``.``, into the current one)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty (give a path, e.g. -o renders/x)")
    return text


def output_folder(text: str) -> Path:
    """:func:`output_path` as a :class:`~pathlib.Path`."""
    return Path(output_path(text))


#: The batch progress display of the commands that render through the batch engine.
PROGRESS_MODES = ("auto", "bar", "plain", "none")


def add_progress(parser: argparse.ArgumentParser) -> None:
    """The ``--progress`` flag of the commands that render through the batch engine."""
    parser.add_argument(
        "--progress",
        default="auto",
        choices=PROGRESS_MODES,
        help="batch progress: auto (a live bar on a terminal, plain lines otherwise), bar, plain, none",
    )


def add_aovs(parser: argparse.ArgumentParser) -> None:
    """``--aovs NAME,NAME,…``: the per-pixel planes of every frame (``render.aovs``)."""
    parser.add_argument(
        "--aovs",
        metavar="NAMES",
        help="also write per-pixel ground truth into the EXR (render.aovs), comma-separated: "
        "depth, position, normal, albedo, uv, instance, class, valid",
    )


def aovs_overrides(args: argparse.Namespace) -> list[str]:
    """``--aovs`` as a ``--set`` override (``render.aovs=[…]``), checked with the scene's keys."""
    if getattr(args, "aovs", None) is None:
        return []
    names = [name.strip() for name in args.aovs.split(",") if name.strip()]
    return ["render.aovs=[" + ", ".join(f'"{name}"' for name in names) + "]"]


def add_frame_overrides(parser: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable), ``--spp`` and ``--aovs``: the fixed overrides of every
    frame of a study or sequence."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="fixed override for every frame (repeatable)",
    )
    parser.add_argument("--spp", type=int, help="samples per pixel (render.spp)")
    add_aovs(parser)


def scene_file(path: str) -> str:
    """``path`` when it names a regular file, else one line (exit 2): "<path>: file not found"."""
    from lenssim.base import inputfile

    if not inputfile.is_file(path):
        raise UserError(f"{path}: file not found")
    return path


def add_exports(parser: argparse.ArgumentParser, *, coco: bool = True, bop: bool = True) -> None:
    """``--coco``, ``--bop`` and ``--rerun FILE.rrd``: the frames' annotations and recording, written
    after the frames from their files (:mod:`lenssim.formats.coco`, :mod:`~lenssim.formats.bop`,
    :mod:`~lenssim.formats.rerun_log`); each turns on the AOV planes it reads."""
    if coco:
        parser.add_argument(
            "--coco",
            action="store_true",
            help="also write coco.json (COCO instance masks as RLE, boxes, areas, categories from the "
            "instance and class planes, which it turns on; needs pip install 'lenssim[coco]')",
        )
    if bop:
        parser.add_argument(
            "--bop",
            action="store_true",
            help="also write the BOP layout into bop/ (scene_camera.json, scene_gt.json, mask/, mask_visib/, "
            "depth/) for the scene's mesh objects; turns on the depth, instance and class planes",
        )
    parser.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        type=output_path,
        help="also write a Rerun recording (images, depth, instance masks with class labels, the camera "
        "and its trajectory); turns on the depth, instance and class planes; needs pip install "
        "'lenssim[rerun]'",
    )


#: The AOV planes each export reads.
EXPORT_PLANES = {
    "coco": ("instance", "class"),
    "bop": ("depth", "instance", "class"),
    "rerun": ("depth", "instance", "class"),
}


def export_planes(args: argparse.Namespace) -> tuple[str, ...]:
    """The planes the exports asked for on the command line need (empty: no export)."""
    out: list[str] = []
    for flag, planes in EXPORT_PLANES.items():
        if getattr(args, flag, None):
            out += [p for p in planes if p not in out]
    return tuple(out)


def check_exports(args: argparse.Namespace) -> None:
    """Refuse (one line, exit 2) an export whose extra is not installed, before anything renders."""
    if getattr(args, "coco", False):
        from lenssim.formats import coco

        coco.require()
    if getattr(args, "rerun", None):
        from lenssim.formats import rerun_log

        rerun_log.require()


def with_planes(current, needed: tuple[str, ...]) -> list[str] | None:
    """``render.aovs`` with the ``needed`` planes added to ``current`` (the scene's or the overrides'
    list); None when ``current`` already holds them (nothing to override)."""
    have = [str(p) for p in current] if isinstance(current, (list, tuple)) else []
    missing = [p for p in needed if p not in have]
    return have + missing if missing else None
