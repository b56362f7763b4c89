"""Convolution of a linear (H, W, C) image with one PSF per channel, by FFT, on a grid larger than the image.

Dr.Jit has no FFT, so this runs on the host with scipy.fft (pocketfft) in float32 / complex64,
``workers`` = the CPU count; a Dr.Jit tensor is copied to the host once (:func:`host_image`).

Edges: none are mirrored. The image given is the rendered area — the frame and the margin the
stage rendered around it (:mod:`lenssim.diffraction.margin`) — and zero beyond it; the stage keeps
the frame (``crop``). The grid is the image plus ``guard`` zero pixels per axis
(:func:`fft_shape`, then scipy.fft.next_fast_len), periodic: the light a PSF carries past the
grid's edge re-enters at the opposite edge, so with a guard g it reaches the frame only after
travelling at least m + g (a margin m on each side of the frame, plus g of zeros); the stage
takes g = the rendered area's own size (at least the PSF array's radius), so wrapped light has
crossed the whole area again (a guard of m alone let a point's wrapped Airy tail add 1.4e-3 to a
128² frame at f/32).

- :func:`convolve_transfer`: the PSF given by its spectrum on the rfft2 grid of that shape
  (:func:`frequencies`; real or complex, one per channel): rfft2, multiply, inverse, crop.

Flux: with T(0) = 1 (a kernel summing to 1) the grid keeps the image's total exactly (to float32
rounding); the frame keeps what lands in it.
"""

from __future__ import annotations

import os

import numpy as np


def workers() -> int:
    return max(1, os.cpu_count() or 1)


def host_image(image) -> np.ndarray:
    """(H, W, C) float32 numpy: a Dr.Jit tensor copied once, a numpy array as it is (float32)."""
    if isinstance(image, np.ndarray):
        return image if image.dtype == np.float32 else image.astype(np.float32)
    return np.array(image, dtype=np.float32)


def fft_shape(height: int, width: int, guard=(0, 0)) -> tuple[int, int]:
    """(n_y, n_x): the FFT grid of an (H, W) image with ``guard`` = (g_x, g_y) zero pixels added
    per axis, each rounded up to scipy.fft.next_fast_len."""
    from scipy import fft

    return (
        fft.next_fast_len(int(height) + int(guard[1]), real=True),
        fft.next_fast_len(int(width) + int(guard[0]), real=True),
    )


def frequencies(shape, pitch_m) -> tuple[np.ndarray, np.ndarray]:
    """(ν_x (n_x//2 + 1,), ν_y (n_y,)) cycles/m of the rfft2 grid of ``shape`` = (n_y, n_x) with
    pixel pitch (p_x, p_y) m."""
    n_y, n_x = shape
    return np.fft.rfftfreq(int(n_x), pitch_m[0]), np.fft.fftfreq(int(n_y), pitch_m[1])


def convolve_transfer(image, transfers, shape, crop=None) -> np.ndarray:
    """``image`` (H, W, C), zero beyond it, convolved per channel c with the PSF whose spectrum on
    the rfft2 grid of ``shape`` (:func:`frequencies`) is ``transfers[c]`` ((n_y, n_x//2 + 1) real
    or complex); the grid is periodic (module docstring). ``crop`` = (y0, x0, h, w): the block of
    the result kept (the frame; default the image's own H × W at (0, 0)). Returns (h, w, C) float32."""
    from scipy import fft

    img = host_image(image)
    h_img, w_img, nc = img.shape
    n_y, n_x = (int(v) for v in shape)
    if n_y < h_img or n_x < w_img:
        raise ValueError(f"convolve_transfer: the grid {n_y}x{n_x} is smaller than the image {h_img}x{w_img}")
    y0, x0, h, w = crop if crop is not None else (0, 0, h_img, w_img)
    n = workers()
    out = np.empty((h, w, nc), np.float32)
    for c in range(nc):
        # the rfft2 of the zero-padded grid, axis by axis: the x transform of the image's rows only
        # (the padding rows' are 0), then the y transform of length n_y
        spec = fft.fft(fft.rfft(img[..., c], n=n_x, axis=1, workers=n), n=n_y, axis=0, workers=n, overwrite_x=True)
        t = transfers[c]
        spec *= np.asarray(t, np.complex64 if np.iscomplexobj(t) else np.float32)
        rows = fft.ifft(spec, axis=0, workers=n, overwrite_x=True)[y0 : y0 + h]  # only the kept rows back in x
        out[..., c] = fft.irfft(rows, n=n_x, axis=1, workers=n, overwrite_x=True)[:, x0 : x0 + w]
    return out
