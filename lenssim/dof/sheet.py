"""Contact sheet: the frames of a sweep as a labelled grid (Pillow).

Columns are the values of the last swept key, rows every combination of the others (in
sweep order, the first key slowest); each row and column is labelled with its values
(``f/2.8``, ``focus 1 m``, ``f 35 mm``, or ``key=value`` for any other key).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.base.atomic import atomic_path

LABELS = {
    "camera.f_number": lambda v: f"f/{v:g}",
    "camera.focus_distance_m": lambda v: f"focus {v:g} m",
    "camera.focal_length_mm": lambda v: f"f = {v:g} mm",
    "camera.aperture_blades": lambda v: f"{v} blades" if v else "round aperture",
}


def label(key: str, value) -> str:
    """Short human label of one swept value."""
    fmt = LABELS.get(key)
    if fmt is not None:
        try:
            return fmt(value)
        except (TypeError, ValueError):
            pass
    short = key.split(".")[-1]
    return f"{short}={value:g}" if isinstance(value, float) else f"{short}={value}"


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def contact_sheet(
    images, params: list[dict], keys: list[str], out_path, tile_width: int = 320, title: str | None = None
) -> Path:
    """Write a labelled grid of ``images`` (paths or (H, W, 3) uint8 arrays) to ``out_path``.

    params: each image's swept values; keys: the swept keys in sweep order (the last one
    gives the columns). Images missing from the grid (failed frames) leave a grey tile.
    """
    from PIL import Image, ImageDraw

    keys = [k for k in keys if k != "render.seed"]
    col_key = keys[-1] if keys else None
    row_keys = keys[:-1]
    col_vals = []
    row_vals = []
    for p in params:
        cv = p.get(col_key) if col_key else None
        rv = tuple(repr(p.get(k)) for k in row_keys)
        if cv not in col_vals:
            col_vals.append(cv)
        if rv not in row_vals:
            row_vals.append(rv)
    tiles = []
    for im in images:
        if isinstance(im, (str, Path)):
            im = Image.open(im).convert("RGB")
        else:
            im = Image.fromarray(np.asarray(im, np.uint8)).convert("RGB")
        tiles.append(im)
    aspect = tiles[0].height / tiles[0].width if tiles else 0.625
    tw, th = int(tile_width), int(round(tile_width * aspect))
    fs = max(12, tw // 18)
    font, big = _font(fs), _font(int(fs * 1.3))
    left = int(fs * 9) if row_keys else 8
    top = int(fs * 2.2) + (int(fs * 2.0) if title else 0)
    gap = 6
    ncol, nrow = max(1, len(col_vals)), max(1, len(row_vals))
    sheet = Image.new("RGB", (left + ncol * (tw + gap), top + nrow * (th + gap) + gap), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((8, 6), title, fill=(235, 235, 235), font=big)
    for j, cv in enumerate(col_vals):
        text = label(col_key, cv) if col_key else ""
        draw.text((left + j * (tw + gap) + tw // 2, top - gap - 2), text, fill=(255, 255, 255), font=big, anchor="mb")
    for i, rv in enumerate(row_vals):
        y = top + i * (th + gap)
        for n, (k, r) in enumerate(zip(row_keys, rv, strict=True)):
            p = next(pp for pp in params if repr(pp.get(k)) == r)
            draw.text(
                (8, y + th // 2 + (n - (len(rv) - 1) / 2) * fs * 1.3),
                label(k, p.get(k)),
                fill=(255, 255, 255),
                font=font,
                anchor="lm",
            )
    for im, p in zip(tiles, params, strict=True):
        j = col_vals.index(p.get(col_key) if col_key else None)
        i = row_vals.index(tuple(repr(p.get(k)) for k in row_keys))
        sheet.paste(im.resize((tw, th), Image.Resampling.LANCZOS), (left + j * (tw + gap), top + i * (th + gap)))
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        sheet.save(tmp, format="PNG")
    return out_path
