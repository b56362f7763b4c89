"""``lenssim doctor``: which Mitsuba variant will run, and why."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser(
        "doctor",
        help="say which Mitsuba variant will run and why",
        description="Report the libLLVM found, where it came from ($DRJIT_LIBLLVM_PATH, a system "
        "folder or a wheel in site-packages; never the current folder) and those "
        "rejected, whether a CUDA GPU works, "
        "and the Mitsuba variant lenssim will use. Exit status 1 if none can run.",
    )
    p.add_argument("--variant", default="auto", help="check a specific variant instead of 'auto'")
    p.add_argument("--spectral", action="store_true", help="check the spectral variants")
    p.add_argument("--render-check", action="store_true", help="also render a tiny test image with the chosen variant")
    p.set_defaults(func=run)


def run(args) -> int:
    import platform

    from lenssim._version import __version__
    from lenssim.rendering import engine

    if not args.variant.strip():
        from lenssim.base.errors import UserError

        raise UserError("--variant: must be a Mitsuba variant name or 'auto' (got '')")
    report = engine.probe(args.variant, spectral=args.spectral)
    import drjit as dr
    import mitsuba as mi

    # the ignore: drjit's stub leaves out __version__
    print(
        f"lenssim {__version__}, Mitsuba {mi.MI_VERSION}, Dr.Jit {dr.__version__}, "  # type: ignore[attr-defined]
        f"Python {platform.python_version()} on {platform.system()} {platform.machine()}"
    )
    for line in report.lines():
        print(line)
    print(_outputs_line())
    print(_extras_line())
    if report.variant is None:
        return 1
    if args.render_check:
        import time

        import numpy as np

        engine.set_variant(report.variant)
        t0 = time.perf_counter()
        img = mi.render(mi.load_dict(mi.cornell_box()), spp=4)
        ok = bool(np.isfinite(np.array(img)).all())
        print(f"render check: {'ok' if ok else 'FAILED'} ({time.perf_counter() - t0:.2f} s)")
        return 0 if ok else 1
    return 0


def _outputs_line() -> str:
    """The OpenEXR library and the EXR codecs it can write (``render.exr_compression``)."""
    from importlib import metadata

    import OpenEXR

    from lenssim.base.exr import EXR_CODECS

    codecs = [name for name, const in EXR_CODECS.items() if hasattr(OpenEXR, const)]
    return (
        f"outputs: OpenEXR {metadata.version('OpenEXR')} (EXR codecs: {', '.join(codecs)}); "
        f"PNG: lenssim.base.png on ISA-L (isal {metadata.version('isal')})"
    )


def _extras_line() -> str:
    """Which optional extras are installed (pip install 'lenssim[NAME]')."""
    from importlib import metadata

    extras = {
        "opencv": "opencv-python-headless",
        "dask": "distributed",
        "slurm": "dask-jobqueue",
        "plot": "matplotlib",
        "emva": "emva1288",
        "video": "imageio-ffmpeg",
    }
    parts = []
    for extra, dist in extras.items():
        try:
            parts.append(f"{extra} ({dist} {metadata.version(dist)})")
        except metadata.PackageNotFoundError:
            parts.append(f"{extra}: not installed")
    return "extras: " + ", ".join(parts)
