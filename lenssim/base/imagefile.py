"""Is a file an image Mitsuba's ``Bitmap`` can read? A cheap check of its header, made when a
scene is validated (textures, environment maps), so a bad file is one line naming the file and
the key instead of Mitsuba's traceback at load time.

Mitsuba 3 detects the format by the file's first bytes (PNG, JPEG, OpenEXR, Radiance RGBE,
PFM, BMP; TGA, which has no signature, by its name). Here each format's header is read:
Pillow opens and verifies PNG, JPEG, BMP and TGA (PNG's chunk CRCs, so a truncated PNG is
found too); OpenEXR reads an EXR's header (and its codec: Mitsuba 3.9 reads neither zstd nor
htj2k); RGBE and PFM headers are parsed and the pixel data's size checked against them.
Nothing here decodes the whole image.
"""

from __future__ import annotations

import re
from pathlib import Path

from lenssim.base import inputfile
from lenssim.base.errors import UserError

#: EXR codecs Mitsuba 3.9's Bitmap cannot decode (OpenEXR >= 3.4 writes them).
EXR_CODECS_MITSUBA_CANNOT_READ = ("ZSTD_COMPRESSION", "HTJ2K256_COMPRESSION", "HTJ2K32_COMPRESSION")
#: The most pixels an image header may claim: Pillow's own limit (it refuses PNG, JPEG, BMP and TGA
#: headers above 2 x ``PIL.Image.MAX_IMAGE_PIXELS``), applied to the formats read here without
#: Pillow. A Radiance or OpenEXR header claiming 100000x100000 px made Mitsuba allocate for it
#: (std::bad_alloc at load time, after the output folder was made).
MAX_PIXELS = 2 * 89_478_485
_SIGNATURES = (
    (b"\x89PNG\r\n\x1a\n", "PNG"),
    (b"\xff\xd8\xff", "JPEG"),
    (b"\x76\x2f\x31\x01", "EXR"),
    (b"#?", "RGBE"),
    (b"PF", "PFM"),
    (b"Pf", "PFM"),
    (b"BM", "BMP"),
)


def image_format(path: Path) -> str | None:
    """The format Mitsuba would read ``path`` as ("PNG", "JPEG", "EXR", "RGBE", "PFM", "BMP",
    "TGA"), from its first bytes (TGA: from its name); None when it is none of them."""
    with open(path, "rb") as fh:
        head = fh.read(16)
    for magic, name in _SIGNATURES:
        if head.startswith(magic):
            return name
    if Path(path).suffix.lower() == ".tga" and len(head) >= 3 and head[2] in (1, 2, 3, 9, 10, 11):
        return "TGA"  # byte 2: the image type (colour-mapped, true-colour, grey; raw or RLE)
    return None


def image_problem(path: str | Path) -> str | None:
    """What keeps Mitsuba from reading ``path`` as an image, in a few words; None if its header
    is sound. Never raises for a bad file (an unreadable one is a problem like any other)."""
    path = Path(path)
    try:
        fmt = image_format(path)
        if fmt is None:
            return (
                "is not an image Mitsuba can read (not PNG, JPEG, OpenEXR, Radiance .hdr, PFM, BMP "
                "or TGA by its first bytes)"
            )
        check = {"EXR": _exr_problem, "RGBE": _rgbe_problem, "PFM": _pfm_problem}.get(fmt, _pillow_problem)
        problem = check(path)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if problem and problem.startswith("codec "):
        return f"is an OpenEXR file whose {problem}"
    return f"is a damaged {fmt} file ({problem})" if problem else None


def _pillow_problem(path: Path) -> str | None:
    from PIL import Image

    try:
        with Image.open(path) as im:
            width, height = im.size
            im.verify()
    except Exception as exc:  # Pillow raises many types for a damaged file
        return str(exc) or type(exc).__name__
    return None if width > 0 and height > 0 else "no pixels"


def _exr_problem(path: Path) -> str | None:
    import OpenEXR

    try:
        header = OpenEXR.File(str(path), header_only=True).header()
    except Exception as exc:
        return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    window = header.get("dataWindow")
    try:
        (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in window)
    except (TypeError, ValueError):
        return "no dataWindow in its header"
    too_big = _too_many_pixels(x1 - x0 + 1, y1 - y0 + 1)
    if too_big:
        return too_big
    codec = header.get("compression")
    codec_name = getattr(codec, "name", str(codec))
    if any(codec_name.endswith(c) or codec_name == c for c in EXR_CODECS_MITSUBA_CANNOT_READ):
        return f"codec {codec_name} Mitsuba 3.9 cannot read (save it with zip, piz or none)"
    return None


def _read_header_lines(path: Path, max_lines: int):
    """Text lines of a header (latin-1), and the byte offset after them."""
    with open(path, "rb") as fh:
        data = fh.read(4096)
    lines: list[str] = []
    pos = 0
    while len(lines) < max_lines:
        end = data.find(b"\n", pos)
        if end < 0:
            break
        lines.append(data[pos:end].decode("latin-1"))
        pos = end + 1
    return lines, pos


def _rgbe_problem(path: Path) -> str | None:
    lines, pos = _read_header_lines(path, 64)
    if "" not in lines:
        return "no end of header"
    after = lines.index("") + 1
    if after >= len(lines) or not re.fullmatch(r"[-+][XY] \d+ [-+][XY] \d+\s*", lines[after]):
        return "no resolution line (e.g. '-Y 512 +X 1024') after the header"
    _, a, _, b = lines[after].split()
    if int(a) < 1 or int(b) < 1:
        return "no pixels"
    too_big = _too_many_pixels(int(b), int(a))
    if too_big:
        return too_big
    if path.stat().st_size <= pos:
        return "no pixel data"
    return None


def _pfm_problem(path: Path) -> str | None:
    tokens, pos = [], 0
    with open(path, "rb") as fh:
        data = fh.read(256)
    for m in re.finditer(rb"\S+", data):  # "PF" / "Pf", width, height, scale, then one whitespace byte
        tokens.append(m.group().decode("latin-1"))
        pos = m.end() + 1
        if len(tokens) == 4:
            break
    if len(tokens) < 4 or tokens[0] not in ("PF", "Pf"):
        return "header is not 'PF|Pf width height scale'"
    try:
        width, height, scale = int(tokens[1]), int(tokens[2]), float(tokens[3])
    except ValueError:
        return f"header {' '.join(tokens)!r} is not 'PF|Pf width height scale'"
    if width < 1 or height < 1 or scale == 0:
        return f"header {' '.join(tokens)!r}: no pixels or a zero scale"
    too_big = _too_many_pixels(width, height)
    if too_big:
        return too_big
    need = width * height * (3 if tokens[0] == "PF" else 1) * 4
    have = path.stat().st_size - pos
    if have < need:
        return f"{have} bytes of pixel data, {need} expected for {width}x{height}"
    return None


def _too_many_pixels(width: int, height: int) -> str | None:
    """The problem of a header claiming ``width`` x ``height`` px beyond :data:`MAX_PIXELS`, or None."""
    if width * height > MAX_PIXELS:
        return f"its header claims {width}x{height} px, more than the {MAX_PIXELS} px an image may have"
    return None


def read_with_opencv(path: str | Path, max_bytes: int = 1 << 32):
    """``cv2.imdecode(<the file>, IMREAD_UNCHANGED)`` for a tool that reads images back (sensor
    analyze, calib verify): a file that is missing, not a regular file or not an image OpenCV can
    decode is a :class:`~lenssim.base.errors.UserError` naming it, and OpenCV's own log lines (``[ WARN:0@…]
    imread_(…): can't open/read file``, ``[ERROR:…] readHeader …``) are silenced, so the error stays one
    line. Returns the array (H, W) or (H, W, C), OpenCV's BGR order. ImportError without OpenCV."""
    import cv2
    import numpy as np

    try:
        data = inputfile.read_bytes(path, max_bytes)
    except inputfile.NotReadable as exc:
        raise UserError(f"{path}: {exc}") from None
    log = getattr(getattr(cv2, "utils", None), "logging", None)
    old = log.getLogLevel() if log is not None else None
    if log is not None:
        log.setLogLevel(log.LOG_LEVEL_SILENT)
    try:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    finally:
        if log is not None:
            log.setLogLevel(old)
    if img is None or img.ndim not in (2, 3):
        raise UserError(f"{path}: not an image OpenCV can read (damaged, or not an image file)")
    return img
