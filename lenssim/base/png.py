"""A fast, deterministic PNG encoder for 8- and 16-bit grey or RGB images (deflate by ISA-L).

Why not Pillow here: Pillow's PNG writer tries filters on every row (libpng's adaptive
heuristic), which costs about as much as the deflate itself. For rendered frames written
by the thousand that was the largest cost after the render: a 640×480 preview took 27–36 ms
in Pillow at ``compress_level=1`` and 10–14 ms here, within 1 % of Pillow's size on the
example scenes (one fixed filter, Sub, does as well on rendered images). The format is the
fixed, simple part of PNG (ISO/IEC 15948, W3C PNG 2nd edition): signature, IHDR, one IDAT
(a zlib stream of the rows, each prefixed with its filter type, here 1 = Sub), IEND; every
chunk is length, type, data, CRC-32. The tests decode its files with Pillow (and OpenCV
when installed) and compare pixels.

The zlib stream is deflated by Intel's ISA-L (the ``isal`` package, ``isal_zlib``: a standard
zlib stream any PNG reader inflates). At its level 2 it is 4–5.5× faster than stdlib zlib at
level 1 for the same size or smaller (a 640×480 preview 1.6 ms instead of 6.5 ms, 1080p 12.5 ms
instead of 53 ms; a 16-bit raw frame 12.6 instead of 69 ms), and the PNGs written beside every
frame were the largest cost after the EXR on fast renders.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from isal import isal_zlib

from lenssim.base.atomic import write_bytes

SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOUR_TYPE = {1: 0, 3: 2}  # channels → PNG colour type: 0 greyscale, 2 truecolour (RGB)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


#: ISA-L's deflate level: 0 (fastest) … 3 (smallest); 2 is as small as stdlib zlib's level 1
LEVEL = 2


def encode(image: np.ndarray, level: int = LEVEL) -> bytes:
    """PNG bytes of ``image``: (H, W) or (H, W, 1) grey, (H, W, 3) RGB; uint8 or uint16.

    ``level``: ISA-L deflate level 0 … 3. Same pixels, level and ISA-L version → same bytes.
    """
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or arr.shape[2] not in _COLOUR_TYPE:
        raise ValueError(f"PNG: expected (H, W), (H, W, 1) or (H, W, 3), got shape {np.shape(image)}")
    if arr.dtype == np.uint8:
        bit_depth = 8
    elif arr.dtype == np.uint16:
        bit_depth = 16
        arr = arr.astype(">u2")  # PNG samples are big-endian
    else:
        raise ValueError(f"PNG: expected uint8 or uint16 samples, got {arr.dtype}")
    h, w, c = arr.shape
    if h < 1 or w < 1:
        raise ValueError(f"PNG: empty image {arr.shape[:2]}")
    raw = np.ascontiguousarray(arr).view(np.uint8).reshape(h, -1)
    bpp = c * arr.itemsize  # bytes per complete pixel: Sub's distance
    rows = np.empty((h, 1 + raw.shape[1]), np.uint8)
    rows[:, 0] = 1  # filter type Sub: each byte minus the byte one pixel to the left, modulo 256
    rows[:, 1 : 1 + bpp] = raw[:, :bpp]
    np.subtract(raw[:, bpp:], raw[:, :-bpp], out=rows[:, 1 + bpp :])
    header = struct.pack(">IIBBBBB", w, h, bit_depth, _COLOUR_TYPE[c], 0, 0, 0)
    return b"".join(
        (
            SIGNATURE,
            _chunk(b"IHDR", header),
            _chunk(b"IDAT", isal_zlib.compress(rows.data, level)),
            _chunk(b"IEND", b""),
        )
    )


def write_png(path, image: np.ndarray) -> None:
    """Write a uint8 or uint16 (H, W), (H, W, 1) or (H, W, 3) image as PNG (deterministic;
    :func:`encode` at :data:`LEVEL`)."""
    write_bytes(path, encode(image))
