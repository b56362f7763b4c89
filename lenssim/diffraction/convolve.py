"""Convolution of a linear (H, W, C) image with one PSF per channel, by FFT, with mirror edges.

Dr.Jit has no FFT, so this runs on the host with scipy.fft (pocketfft) in float32 / complex64,
``workers`` = the CPU count; a Dr.Jit tensor is copied to the host once (:func:`host_image`).

Edge mode ("mirror"): the frame's edges reflect — light that the PSF carries out of the frame
comes back in, mirrored at the edge it crossed (half-sample symmetric, numpy's "symmetric"), and
nothing wraps around to the opposite edge. For a PSF mirror-symmetric in x and y this is the same
as taking the scene beyond the frame to be the frame's mirror image. It is exact to any PSF size
(no truncation): the reflections of the frame tile the plane with period (2H, 2W), so a circular
convolution of the zero-padded (2H, 2W) image, folded back onto the frame, *is* the infinite
series of reflections; and it keeps the flux exactly for any PSF.

- :func:`convolve_transfer_dct`: a PSF mirror-symmetric in x and in y (the circle), given by its
  spectrum on the DCT grid (:func:`dct_frequencies`): DCT-II, multiply, inverse DCT-II — the
  symmetric convolution theorem (Martucci 1994), at the cost of two real FFTs of the frame.
- :func:`convolve_transfer_fft`: any PSF (a rotated polygon), given by its spectrum on the rfft
  grid of the (2H, 2W) period (:func:`fft_frequencies`): zero-pad, multiply, fold back.
- :func:`convolve_kernels`: an explicit kernel array per channel (e.g. a pupil-function PSF),
  linear convolution of the mirror-padded image (pad = the kernel's half size), FFT size
  :func:`scipy.fft.next_fast_len`.

Flux: with T(0) = 1 (a kernel summing to 1) the frame's total is kept (to float32 rounding) on
both transfer paths, whatever the PSF; :func:`convolve_kernels` keeps it for mirror-symmetric kernels.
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


def dct_frequencies(height: int, width: int, pitch_m) -> tuple[np.ndarray, np.ndarray]:
    """(ν_x (W,), ν_y (H,)) cycles/m of the DCT-II grid of an (H, W) image with pitch (p_x, p_y):
    ν = k / (2·n·p), k = 0 … n − 1."""
    return (np.arange(width) / (2.0 * width * pitch_m[0]), np.arange(height) / (2.0 * height * pitch_m[1]))


def fft_frequencies(height: int, width: int, pitch_m) -> tuple[np.ndarray, np.ndarray]:
    """(ν_x (W + 1,), ν_y (2H,)) cycles/m of the rfft2 grid of the (2H, 2W) period."""
    return np.fft.rfftfreq(2 * width, pitch_m[0]), np.fft.fftfreq(2 * height, pitch_m[1])


def convolve_transfer_dct(image, transfers) -> np.ndarray:
    """``image`` (H, W, C) convolved per channel c with the PSF whose spectrum on the DCT grid is
    ``transfers[c]`` ((H, W) real, :func:`dct_frequencies`; a PSF mirror-symmetric in x and y),
    mirror edges. Returns (H, W, C) float32."""
    from scipy import fft

    img = host_image(image)
    # all channels at once along axes 0 and 1 (pocketfft runs the interleaved channels' 1-D
    # transforms together; no per-plane copies); dctn's output is a new array, the inverse in place
    spec = fft.dctn(img, type=2, axes=(0, 1), norm="ortho", workers=workers())
    for c in range(img.shape[2]):
        spec[..., c] *= np.asarray(transfers[c], np.float32)
    return fft.idctn(spec, type=2, axes=(0, 1), norm="ortho", workers=workers(), overwrite_x=True)


def folded(period: np.ndarray, h: int, w: int) -> np.ndarray:
    """(2H, 2W) -> (H, W): one period of the reflected series folded back onto the frame (each
    reflection's light added at its mirror position)."""
    return (period[:h, :w] + period[:h, 2 * w - 1:w - 1:-1] + period[2 * h - 1:h - 1:-1, :w]
            + period[2 * h - 1:h - 1:-1, 2 * w - 1:w - 1:-1])


def convolve_transfer_fft(image, transfers) -> np.ndarray:
    """``image`` (H, W, C) convolved per channel with the PSF whose spectrum on the rfft grid of the
    (2H, 2W) period is ``transfers[c]`` ((2H, W + 1) real or complex, :func:`fft_frequencies`),
    mirror edges (reflecting: the image zero-padded to (2H, 2W), convolved circularly, folded
    back by :func:`folded`). Returns (H, W, C) float32."""
    from scipy import fft

    img = host_image(image)
    h, w = img.shape[:2]
    n = workers()
    out = np.empty_like(img)
    for c in range(img.shape[2]):
        # the rfft2 of the zero-padded (2H, 2W) period, axis by axis: the x transform of the H
        # image rows only (the padding rows' are 0), then the y transform of length 2H
        spec = fft.fft(fft.rfft(img[..., c], n=2 * w, axis=1, workers=n), n=2 * h, axis=0, workers=n,
                       overwrite_x=True)
        spec *= np.asarray(transfers[c], np.complex64 if np.iscomplexobj(transfers[c]) else np.float32)
        rows = fft.ifft(spec, axis=0, workers=n, overwrite_x=True)
        # the fold of :func:`folded` along y before the x transform (both linear, on separate axes):
        # half the rows to transform back
        rows = rows[:h] + rows[2 * h - 1:h - 1:-1]
        period = fft.irfft(rows, n=2 * w, axis=1, workers=n, overwrite_x=True)
        np.add(period[:, :w], period[:, 2 * w - 1:w - 1:-1], out=out[..., c])
    return out


def convolve_kernels(image, kernels) -> np.ndarray:
    """``image`` (H, W, C) convolved per channel with ``kernels[c]`` ((kh, kw), odd sides, centred
    on (kh // 2, kw // 2), axis 0 = y; normalise it to sum 1 to keep flux), mirror edges (the image
    padded symmetrically by the kernel's half size: exact as long as that is within the frame,
    repeated mirrors beyond). Linear convolution by rfft2 at scipy.fft.next_fast_len sizes.
    Returns (H, W, C) float32."""
    from scipy import fft

    img = host_image(image)
    h, w, nc = img.shape
    out = np.empty_like(img)
    for c in range(nc):
        k = np.asarray(kernels[c], np.float32)
        kh, kw = k.shape
        if kh % 2 == 0 or kw % 2 == 0:
            raise ValueError(f"kernel {c}: odd sides needed (got {kh}x{kw})")
        ry, rx = kh // 2, kw // 2
        padded = np.pad(img[..., c], ((ry, ry), (rx, rx)), mode="symmetric")
        shape = (fft.next_fast_len(padded.shape[0] + kh - 1, real=True),
                 fft.next_fast_len(padded.shape[1] + kw - 1, real=True))
        full = fft.irfft2(fft.rfft2(padded, shape, workers=workers()) * fft.rfft2(k, shape, workers=workers()),
                          shape, workers=workers())
        out[..., c] = full[2 * ry:2 * ry + h, 2 * rx:2 * rx + w]
    return out
