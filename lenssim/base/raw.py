"""Raw sensor frames, value = DN (no scaling): 16-bit PNG (one channel for a mosaic or mono
frame, RGB otherwise; at most 16 bits) and TIFF (uint16, or uint32 above 16 bits, via tifffile),
and reading them back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.base import inputfile
from lenssim.base.atomic import atomic_path
from lenssim.base.errors import UserError
from lenssim.base.imagefile import read_with_opencv
from lenssim.base.png import write_png


def check_dn(dn: np.ndarray, max_bits: int) -> np.ndarray:
    """``dn`` as an integer array that fits ``max_bits`` (16: a PNG), or a UserError saying why not."""
    dn = np.asarray(dn)
    if dn.dtype.kind not in "ui":
        raise UserError(f"raw output needs integer DN (got {dn.dtype}); turn the quantisation stage on")
    if max_bits == 16 and dn.size and int(dn.max()) > 0xFFFF:
        raise UserError("raw PNG holds at most 16 bits; write TIFF for deeper ADCs")
    return dn


def write_raw_png(path, dn: np.ndarray) -> None:
    """16-bit PNG, value = DN. (H, W) → grey; (H, W, 3) → RGB."""
    write_png(path, check_dn(dn, 16).astype(np.uint16))


def write_raw_tiff(path, dn: np.ndarray, description: str | None = None) -> None:
    """Uncompressed TIFF, value = DN (uint16, or uint32 above 16 bits)."""
    dn = check_dn(dn, 32)
    dt = np.uint16 if dn.size == 0 or int(dn.max()) <= 0xFFFF and dn.dtype.itemsize <= 2 else np.uint32
    dn = dn.astype(dt)
    import tifffile

    with atomic_path(path) as tmp:
        tifffile.imwrite(
            tmp, dn, photometric="rgb" if dn.ndim == 3 else "minisblack", description=description, metadata=None
        )


def read_raw(path) -> np.ndarray:
    """Read a raw PNG / TIFF back as written (DN values, RGB order). A file that is missing, not a
    regular file or not a readable image is a :class:`UserError` naming it."""
    path = Path(path)
    if path.suffix.lower() in (".tif", ".tiff", ".dng"):
        import tifffile

        if not inputfile.is_file(path):
            raise UserError(f"{path}: file not found (or not a regular file)")
        try:
            img = tifffile.imread(path)
        except Exception as exc:  # tifffile raises many types for a damaged file
            raise UserError(
                f"{path}: not a TIFF file tifffile can read "
                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
            ) from None
        if img.ndim not in (2, 3):
            raise UserError(f"{path}: not a 2-D image ({img.ndim} dimensions)")
        return img
    try:
        img = read_with_opencv(path)
        return img[..., ::-1] if img.ndim == 3 else img
    except ImportError:
        from PIL import Image

        return np.asarray(Image.open(path))
