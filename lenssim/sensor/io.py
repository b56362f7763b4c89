"""Writing (and reading back) sensor outputs. Every writer goes through :func:`lenssim.atomic.atomic_path`.

- raw PNG   16-bit, value = DN (no scaling); one channel for a mosaic/mono frame, 3 (RGB order) otherwise.
            PNG holds at most 16 bits: deeper ADCs must use TIFF.
- raw TIFF  uint16 or uint32 (bit depth > 16), value = DN, via tifffile (Pillow fallback for 16-bit mono).
- EXR       float32 channels (e.g. ``electrons``), via OpenEXR.
- preview   8-bit sRGB PNG.
- DNG       a minimal DNG 1.4 (CFA or linear-raw mono) through tifffile, with black / white level,
            CFA pattern and a colour matrix, so raw developers (dcraw, RawTherapee, darktable) open it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.atomic import atomic_path
from lenssim.errors import UserError


def _check_dn(dn: np.ndarray, max_bits: int) -> np.ndarray:
    dn = np.asarray(dn)
    if dn.dtype.kind not in "ui":
        raise UserError(f"raw output needs integer DN (got {dn.dtype}); turn the quantisation stage on")
    if max_bits == 16 and dn.size and int(dn.max()) > 0xFFFF:
        raise UserError("raw PNG holds at most 16 bits; write TIFF for deeper ADCs")
    return dn


def write_raw_png(path, dn: np.ndarray) -> None:
    """16-bit PNG, value = DN. (H, W) → grey; (H, W, 3) → RGB."""
    from lenssim.io import write_png

    write_png(path, _check_dn(dn, 16).astype(np.uint16))


def write_raw_tiff(path, dn: np.ndarray, description: str | None = None) -> None:
    """Uncompressed TIFF, value = DN (uint16, or uint32 above 16 bits)."""
    dn = _check_dn(dn, 32)
    dt = np.uint16 if dn.size == 0 or int(dn.max()) <= 0xFFFF and dn.dtype.itemsize <= 2 else np.uint32
    dn = dn.astype(dt)
    import tifffile

    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, dn, photometric="rgb" if dn.ndim == 3 else "minisblack",
                         description=description, metadata=None)


def read_raw(path) -> np.ndarray:
    """Read a raw PNG / TIFF back as written (DN values, RGB order). A file that is missing, not a
    regular file or not a readable image is a :class:`UserError` naming it."""
    path = Path(path)
    if path.suffix.lower() in (".tif", ".tiff", ".dng"):
        import tifffile

        from lenssim import inputfile

        if not inputfile.is_file(path):
            raise UserError(f"{path}: file not found (or not a regular file)")
        try:
            img = tifffile.imread(path)
        except Exception as exc:  # tifffile raises many types for a damaged file
            raise UserError(f"{path}: not a TIFF file tifffile can read ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
        if img.ndim not in (2, 3):
            raise UserError(f"{path}: not a 2-D image ({img.ndim} dimensions)")
        return img
    try:
        from lenssim.imagefile import read_with_opencv

        img = read_with_opencv(path)
        return img[..., ::-1] if img.ndim == 3 else img
    except ImportError:
        from PIL import Image

        return np.asarray(Image.open(path))


def write_electrons_exr(path, electrons: np.ndarray) -> None:
    """The collected electrons as EXR channel ``electrons`` (or electrons.R/G/B for 3-colour frames)."""
    from lenssim.io import write_exr

    if electrons.ndim == 3:
        write_exr(path, {f"electrons.{c}": electrons[..., i] for i, c in enumerate("RGB")})
    else:
        write_exr(path, {"electrons": electrons})


def read_exr(path) -> dict[str, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {k: np.array(v.pixels) for k, v in f.channels().items()}


def write_preview_png(path, rgb8: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(rgb8, dtype=np.uint8), mode="RGB").save(tmp, format="PNG")


def write_dng(path, dn: np.ndarray, cfg, colour_matrix: np.ndarray | None = None,
              exposure_s: float | None = None, f_number: float | None = None) -> None:
    """Minimal DNG 1.4 of a raw frame (CFA mosaic or monochrome), readable by dcraw-based developers.

    ``colour_matrix``: 3×3 XYZ(D65) → camera (DNG ColorMatrix1); default: the inverse of sRGB→XYZ
    times the sensor's own response, or the identity-like sRGB one when not given.
    """
    import tifffile

    dn = _check_dn(dn, 16).astype(np.uint16)
    if dn.ndim != 2:
        raise UserError("DNG output needs a single-channel raw frame (turn the cfa stage on)")
    h, w = dn.shape
    srat = lambda v: [(int(round(x * 10000)), 10000) for x in np.ravel(v)]  # noqa: E731
    tags = [
        (50706, "B", 4, (1, 4, 0, 0), True),          # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),          # DNGBackwardVersion
        (50708, "s", 0, f"lenssim {cfg.name}", True),  # UniqueCameraModel
        (50714, "H", 1, (int(round(cfg.black_level_dn)),), True),   # BlackLevel
        (50717, "I", 1, (int(cfg.dn_max),), True),    # WhiteLevel
    ]
    if exposure_s:
        tags.append((33434, "2I", 1, (max(1, int(round(exposure_s * 1e6))), 1000000), True))  # ExposureTime
    if f_number:
        tags.append((33437, "2I", 1, (int(round(f_number * 100)), 100), True))  # FNumber
    if cfg.is_colour:
        from lenssim.sensor.cfa import pattern_block

        if colour_matrix is None:
            # sRGB(D65) linear → XYZ, IEC 61966-2-1; camera ≈ response·(XYZ→sRGB)
            srgb_to_xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
            from lenssim.sensor.pipeline import Optics, response_for

            m = response_for(cfg, Optics(1.0), 3)
            m = m / m.sum(axis=1).max()
            colour_matrix = m @ np.linalg.inv(srgb_to_xyz)
            colour_matrix = colour_matrix / colour_matrix[1].sum()
        tags += [
            (33421, "H", 2, (2, 2), True),                                  # CFARepeatPatternDim
            (33422, "B", 4, tuple(int(x) for x in pattern_block(cfg.cfa).ravel()), True),  # CFAPattern
            (50710, "B", 3, (0, 1, 2), True),                               # CFAPlaneColor
            (50711, "H", 1, (1,), True),                                    # CFALayout: rectangular
            (50721, "2i", 9, [v for r in srat(colour_matrix) for v in r], True),  # ColorMatrix1 (SRATIONAL)
            (50778, "H", 1, (21,), True),                                   # CalibrationIlluminant1: D65
        ]
        photometric = 32803  # CFA
    else:
        photometric = 1  # written as BlackIsZero, then marked LinearRaw below
    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, dn, photometric=photometric, subfiletype=0, extratags=tags,
                         software="lenssim", metadata=None)
        if not cfg.is_colour:
            # The DNG specification allows raw data only as CFA or LinearRaw (34892), and LibRaw
            # refuses a BlackIsZero one; tifffile writes LinearRaw only with 3 samples per pixel,
            # so the one-sample monochrome frame gets its tag rewritten in place.
            with tifffile.TiffFile(tmp, mode="r+b") as tif:
                tif.pages[0].tags["PhotometricInterpretation"].overwrite(34892)
    return None


def write_frame(out_stem, frame, cfg, *, png: bool = True, tiff: bool = True, exr: bool = True,
                preview: bool = True, dng: bool = False, truth_extra: dict | None = None) -> dict:
    """Write one :class:`~lenssim.sensor.pipeline.SensorFrame` as ``<stem>_raw.png``, ``<stem>_raw.tiff``,
    ``<stem>_electrons.exr``, ``<stem>_preview.png``, optionally ``<stem>.dng``, and ``<stem>.json``
    (the sensor parameters and the frame statistics, incl. clipped-pixel counts). Returns the truth.

    The files are one set (:func:`lenssim.atomic.file_set`): renamed into place together when
    all are written, the JSON last; after a failure none of them is there under its final name."""
    from lenssim.atomic import file_set

    with file_set():
        return _write_frame_files(Path(out_stem), frame, cfg, png, tiff, exr, preview, dng, truth_extra)


def _write_frame_files(stem: Path, frame, cfg, png, tiff, exr, preview, dng, truth_extra) -> dict:
    import json

    from lenssim.atomic import write_text

    files = {}
    deep = frame.dn.dtype.kind in "ui" and frame.dn.dtype.itemsize > 2
    if png and frame.dn.dtype.kind in "ui" and not deep:
        files["raw_png"] = stem.name + "_raw.png"
        write_raw_png(stem.parent / files["raw_png"], frame.dn)
    if tiff and frame.dn.dtype.kind in "ui":
        files["raw_tiff"] = stem.name + "_raw.tiff"
        write_raw_tiff(stem.parent / files["raw_tiff"], frame.dn)
    if exr:
        files["electrons_exr"] = stem.name + "_electrons.exr"
        write_electrons_exr(stem.parent / files["electrons_exr"], frame.electrons)
    if preview and frame.preview is not None:
        files["preview_png"] = stem.name + "_preview.png"
        write_preview_png(stem.parent / files["preview_png"], frame.preview)
    if dng and frame.dn.ndim == 2 and not deep:
        files["dng"] = stem.name + ".dng"
        write_dng(stem.parent / files["dng"], frame.dn, cfg, exposure_s=frame.stats.get("exposure_s"),
                  f_number=frame.stats.get("f_number"))
    truth = {"sensor": cfg.to_truth(), "frame": frame.stats, "files": files,
             "raw_encoding": "value = DN (no scaling); CFA pattern at pixel (0,0) as sensor.cfa"}
    if truth_extra:
        truth.update(truth_extra)
    write_text(stem.parent / (stem.name + ".json"), json.dumps(truth, indent=1))
    return truth
