"""Output files: linear float EXR (OpenEXR), sRGB PNG preview, JSON ground truth.

Every writer goes through :func:`lenssim.atomic.atomic_path`: the file appears complete
or not at all. Writers are deterministic (same pixels → same bytes), so the same seed
gives byte-identical images.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from lenssim.atomic import atomic_path, write_bytes, write_text


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer function; input linear in [0, 1], output in [0, 1]."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


_SRGB_LUT_SIZE = 1 << 16
_SRGB_LUT = None


def _srgb_lut() -> np.ndarray:
    """uint8 sRGB codes for linear values k/65535: within 0.05 of a code of the exact encoding."""
    global _SRGB_LUT
    if _SRGB_LUT is None:
        x = np.arange(_SRGB_LUT_SIZE, dtype=np.float64) / (_SRGB_LUT_SIZE - 1)
        _SRGB_LUT = np.round(srgb_encode(x) * 255.0).astype(np.uint8)
    return _SRGB_LUT


def preview_8bit(image: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """(H, W, C) linear radiance → (H, W, 3 or 1) uint8 sRGB, values above 1 clipped, NaN → 0."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    if img.shape[2] > 3:
        img = img[..., :3]
    top = np.float32(_SRGB_LUT_SIZE - 1)
    idx = np.multiply(img, np.float32(top * exposure))
    np.fmax(idx, np.float32(0.0), out=idx)  # fmax drops NaN: NaN → 0, and -inf → 0
    np.fmin(idx, top, out=idx)  # +inf → the top code
    idx += np.float32(0.5)
    return _srgb_lut()[idx.astype(np.uint16)]


def write_png(path, image: np.ndarray) -> None:
    """Write a uint8 or uint16 (H, W), (H, W, 1) or (H, W, 3) image as PNG (deterministic;
    :mod:`lenssim.png`, zlib level 1)."""
    from lenssim import png

    write_bytes(path, png.encode(image))


def _header_value(value):
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape in ((3, 3), (4, 4), (2,), (3,)):
        # C order: the OpenEXR binding reads the buffer as it lies, ignoring strides (a
        # transposed view would be stored untransposed)
        return np.ascontiguousarray(arr, dtype=np.float32)
    return json.dumps(np.asarray(value).tolist())


#: lenssim's names of the lossless OpenEXR codecs → the OpenEXR module's constants. zip (16
#: scanlines per block) is read by every EXR reader; zstd and htj2k (high-throughput JPEG 2000,
#: 256 scanlines per block) only by OpenEXR >= 3.4 (Mitsuba 3.9's Bitmap cannot read them);
#: none writes fastest, largest.
EXR_CODECS = {"zip": "ZIP_COMPRESSION", "zips": "ZIPS_COMPRESSION", "piz": "PIZ_COMPRESSION",
              "rle": "RLE_COMPRESSION", "zstd": "ZSTD_COMPRESSION", "htj2k": "HTJ2K256_COMPRESSION",
              "none": "NO_COMPRESSION"}


def write_exr(path, channels: dict[str, np.ndarray], attributes: dict | None = None,
              compression: str = "zip") -> None:
    """Write float32 channels to an OpenEXR file, losslessly (``compression``: a key of
    :data:`EXR_CODECS`).

    ``channels`` maps a name to (H, W) or (H, W, 3) arrays; the name ``"RGB"`` with a
    3-channel array writes R, G, B. ``attributes`` are extra header entries: 3×3/4×4
    matrices become m33f/m44f, 2/3-vectors v2f/v3f, strings stay strings, anything else is
    stored as a JSON string.
    """
    import OpenEXR

    header = {"compression": getattr(OpenEXR, EXR_CODECS[compression]), "type": OpenEXR.scanlineimage}
    for key, value in (attributes or {}).items():
        header[key] = value if isinstance(value, str) else _header_value(value)
    data = {name: np.ascontiguousarray(arr, dtype=np.float32) for name, arr in channels.items()}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, data).write(str(tmp))


def read_exr(path) -> tuple[dict[str, np.ndarray], dict]:
    """Read an EXR; returns (channels, header). RGB channels come back as one "RGB" array."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        header = dict(f.header())
        channels = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    return channels, header


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating,)):
        obj = float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


_NUMBER_LIST = re.compile(r"\[\s*([-+0-9.eE, \n\"infa]+?)\s*\]")


def dumps(data: dict) -> str:
    """JSON with indentation, but lists of numbers (matrix rows, vectors) on one line."""
    text = json.dumps(_jsonable(data), indent=2, ensure_ascii=False)
    return _NUMBER_LIST.sub(lambda m: "[" + ", ".join(p.strip() for p in m.group(1).split(",")) + "]", text)


def toml_text(document: dict, comment: str = "") -> str:
    """A TOML document for ``document`` (a dict of TOML values; numpy values become plain ones),
    written by tomli-w, the one TOML writer of lenssim, with ``comment`` lines on top."""
    import tomli_w

    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + tomli_w.dumps(_jsonable(document))


def write_json(path, data: dict) -> None:
    write_text(path, dumps(data) + "\n")


def read_json(path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))
