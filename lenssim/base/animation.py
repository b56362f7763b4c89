"""Animations of a run's frames: a looping GIF (Pillow) or an H.264 MP4 (imageio-ffmpeg, the
``video`` extra). Used by the dolly zoom and by sequences."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lenssim.base.atomic import atomic_path


def write_animation(pngs, path, fps: float) -> Path:
    """An animated GIF (Pillow, looping) or an MP4 (H.264 through imageio-ffmpeg, extra ``video``)
    of the frames, at ``fps`` frames per second."""
    from PIL import Image

    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix == ".gif":
            frames = [Image.open(p).convert("RGB") for p in pngs]
            frames[0].save(
                tmp, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000.0 / fps), loop=0
            )
        else:
            import imageio.v3 as iio

            video = np.stack([np.asarray(Image.open(p).convert("RGB")) for p in pngs])
            # H.264 in yuv420p needs even sizes (macro_block_size=2: an odd size is resized by 1 px)
            iio.imwrite(tmp, video, extension=".mp4", fps=fps, plugin="FFMPEG", macro_block_size=2)
    return path
