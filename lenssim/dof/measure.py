"""Blur-disk diameter measured from an image: the edge-spread function of a slanted edge.

Method (the slanted-edge idea of ISO 12233, with a parametric fit instead of binning):

1. The target is a uniformly emitting rectangle, fronto-parallel to the camera, its sides
   tilted (~5°) against the pixel grid so that the pixels sample the edge at every sub-pixel
   phase ("super-sampled" ESF). Its geometry is known (:mod:`lenssim.dof.targets`) and gives
   each side as a segment a→b in the image; the fit refines the edge's offset and angle.
2. Through a thin lens a fronto-parallel plane at depth z is imaged as its sharp chief-ray
   image convolved with the uniform blur disk of diameter D = c(z) / pitch (pixels). Across a
   straight edge the image is therefore ``lo + (hi − lo)·E_R(x)`` with x the signed distance
   from the edge (positive inside) and E_R the fraction of a disk of radius R = D/2 lying
   beyond a chord at distance x:

       E_R(x) = 1/2 + (x·√(R² − x²) + R²·asin(x/R)) / (π·R²),   |x| < R

   (its derivative, the line-spread function, is the disk's chord profile
   LSF(x) = (2/(πR²))·√(R² − x²), of variance R²/4 = D²/16).
3. A pixel integrates the image over its unit square (the renderer's box filter): along the
   edge normal n that is a convolution of E_R with the projection of the square onto n, a
   trapezoid = box(|n_x|) ∗ box(|n_y|) (variance (n_x² + n_y²)/12 = 1/12 px², the "+1/12" of a
   moment method). The model ESF is computed on a 0.01 px grid (E_R convolved with that
   trapezoid) and interpolated at every pixel centre's distance from the edge.
4. Least squares (scipy) over the pixels of a strip along the middle of the edge fits lo, hi,
   the edge offset, a small angle correction and R. A first pass uses a wide strip (the
   middle half of the side, ±0.45 side lengths across); the second pass keeps the strip
   inside ``R + 5`` px across and trims ``R + 3`` px at both ends so the blurred corners and
   neighbouring sides do not enter. The targets must be further apart in the image than the
   largest blur.

Other terms: the target is emissive and uniform (no texture, no shading), so the source adds
nothing; the renderer's sample weight is 1 (no cos⁴ falloff to tilt the plateaus); Monte-Carlo
noise averages out over thousands of pixels. With non-square pixels a disk of diameter c on
the sensor is an ellipse in pixel units; across an edge with unit normal n (pixel frame) its
profile is again a chord profile, of radius R_n = (c/2)·√((n_x/p_x)² + (n_y/p_y)²), which is
what :func:`predicted_radius_px` returns and what the fit measures.

Accuracy: on noise-free synthetic edges (64×64 sub-sampled pixels) the fit recovers D within
0.02 % from 2 px up (0.1 % at 1 px); rendered targets agree with the thin-lens prediction within 1 % from
2 px up (tests/dof).

With diffraction (``[lens.diffraction] model = "airy"``) the image is the geometric image
convolved with the Airy pattern of the working f-number N = z′/D at each channel's wavelength
λ, so the blur across an edge is disk ⊗ Airy ⊗ pixel box. :class:`Diffraction` holds λ·N of
every channel; :func:`fit_edge` given one fits that model (:func:`diffraction_esf`) and its R
is the *geometric* part alone. The Airy pattern's line-spread function is computed once per λN
(in pixels across the edge) as the cosine transform of the circular pupil's MTF
(:func:`lenssim.diffraction.optics.circular_mtf`; the LSF is the 1-D Fourier transform of the
OTF's slice, Goodman §6.3 / Boreman, *Modulation Transfer Function in Optical and
Electro-Optical Systems*, §1.3) on the 0.01 px grid, by FFT. Its tails fall as 1/x² (the Airy
irradiance as r⁻³), so it is cut at the fit window plus R: cutting and renormalising an LSF
maps the ESF inside the window affinely (a·E + b), which the fitted plateaus lo, hi absorb
exactly. The image's channels are averaged, so the model is the mean of the channels' models:
right for a grey target (equal contrast in every channel), which the shipped targets are.

The *total* blur, model-free, is the disk-equivalent diameter: the plain disk model fitted to
the same edge (``diameter_px`` of a fit without :class:`Diffraction`), the diameter of the
uniform disk whose edge profile matches best. A second-moment width (4σ of the LSF) is not
used because the Airy pattern has none: its irradiance falls as r⁻³ (J1(v)² ~ 2cos²(…)/(πv),
Born & Wolf §8.5.2), so ∫ r²·I dA diverges and the LSF's variance depends on where it is
cut. A pure Airy pattern's disk-equivalent diameter is about 1.5 λN (``tests/dof``), not the
2.44 λN of its first dark ring, which is why the measured total falls below the quadrature
rule √(c² + (2.44 λN)²) where diffraction dominates. :func:`disk_equivalent_diameter_px`
predicts that reading from the model (c ⊗ Airy ⊗ pixel), within 0.25 % of the plain fit of an
independent synthetic edge (tests/dof), so the measured total can be held to a prediction.
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from lenssim.diffraction.optics import airy_diameter, circular_mtf

GRID_STEP_PX = 0.01


def disk_esf(x, radius):
    """Fraction of a uniform disk of ``radius`` (px) beyond a chord at signed distance ``x`` (px).

    0 for x ≤ −R, 1 for x ≥ R; R → 0 gives the unit step.
    """
    x = np.asarray(x, np.float64)
    r = max(float(radius), 1e-9)
    u = np.clip(x / r, -1.0, 1.0)
    return 0.5 + (u * np.sqrt(1.0 - u * u) + np.arcsin(u)) / np.pi


def _box_taps(width: float, step: float) -> np.ndarray:
    """A box of ``width`` sampled on a grid of ``step``: odd length, centred, the end taps
    weighted by their overlap with the box (so the width is exact, not rounded to the grid)."""
    half = 0.5 * abs(width) / step
    if half < 1e-9:
        return np.ones(1)
    j_max = int(math.ceil(half - 0.5)) if half > 0.5 else 0
    j = np.arange(-j_max, j_max + 1, dtype=np.float64)
    w = np.clip(np.minimum(j + 0.5, half) - np.maximum(j - 0.5, -half), 0.0, None)
    return w / w.sum()


def pixel_esf(x, radius, normal):
    """The ESF seen by unit-square pixels: :func:`disk_esf` convolved with the square's
    projection onto the edge normal ``normal`` (unit 2-vector, pixel frame)."""
    x = np.asarray(x, np.float64)
    r = max(float(radius), 0.0)
    a, b = abs(float(normal[0])), abs(float(normal[1]))
    h = GRID_STEP_PX
    half = r + 0.5 * (a + b) + 2 * h
    grid = np.arange(-half - h * 60, half + h * 60 + h / 2, h)
    e = disk_esf(grid, r) if r > 0 else np.clip(grid / h + 0.5, 0.0, 1.0)
    kernel = np.convolve(_box_taps(a, h), _box_taps(b, h))
    k = len(kernel)
    padded = np.concatenate([np.zeros(k), e, np.ones(k)])
    conv = np.convolve(padded, kernel, mode="same")[k:-k]  # odd, centred kernel: no shift
    return np.interp(x, grid, conv, left=0.0, right=1.0)


@dataclasses.dataclass(frozen=True)
class Diffraction:
    """The Airy blur of a frame, for :func:`fit_edge`.

    lambda_n_m: λ·N (metres) of every image channel, N the working f-number z′/D (> 0 each).
    pixel_pitch_m: (p_x, p_y) metres. weights: per channel (default equal), summing to anything > 0.
    """

    lambda_n_m: tuple
    pixel_pitch_m: tuple
    weights: tuple | None = None

    def lambda_n_px(self, normal) -> np.ndarray:
        """λN of each channel in pixels across an edge with unit normal ``normal`` (pixel frame)."""
        scale = math.hypot(normal[0] / self.pixel_pitch_m[0], normal[1] / self.pixel_pitch_m[1])
        return np.asarray(self.lambda_n_m, np.float64) * scale

    def airy_diameter_px(self, normal) -> np.ndarray:
        """Airy diameter 2.44·λN of each channel, in pixels across the edge."""

        return airy_diameter(self.lambda_n_px(normal), 1.0)

    def kernel(self, normal, half_width_px: float) -> np.ndarray:
        """The channels' mean Airy LSF on the :data:`GRID_STEP_PX` grid, ±``half_width_px``
        (odd length, centred, unit sum)."""
        lam = self.lambda_n_px(normal)
        w = np.ones(len(lam)) if self.weights is None else np.asarray(self.weights, np.float64)
        half = int(math.ceil(half_width_px / 8.0)) * 8  # few distinct widths: cached
        # one term per channel (at least one): an array, not sum()'s 0 of an empty sum
        out = cast(np.ndarray, sum(wi * airy_lsf(round(float(li), 6), half) for wi, li in zip(w, lam, strict=True)))
        return out / out.sum()


_AIRY_LSF_CACHE: dict = {}


def airy_lsf(lambda_n_px: float, half_width_px: float) -> np.ndarray:
    """Line-spread function of the Airy pattern with λN = ``lambda_n_px`` (pixels) sampled on the
    :data:`GRID_STEP_PX` grid over ±``half_width_px`` (odd length, centred on 0, unit sum).

    LSF(x) = 2∫₀^{1/λN} MTF(ν)·cos(2πνx) dν with the circular pupil's MTF
    (:func:`lenssim.diffraction.optics.circular_mtf`), evaluated by an inverse real FFT of period
    ≥ 64 half widths: the MTF is band-limited, so the samples are exact but for the period's
    wrapped-around tails, a near-constant that moves the ESF by < 2e-6 (vs direct quadrature of
    the Airy irradiance, tests/dof)."""

    key = (float(lambda_n_px), float(half_width_px))
    hit = _AIRY_LSF_CACHE.get(key)
    if hit is not None:
        return hit
    if not lambda_n_px > 0:
        raise ValueError(f"λN must be > 0 px (got {lambda_n_px!r})")
    h = GRID_STEP_PX
    m = int(math.ceil(half_width_px / h))
    n = 1 << int(math.ceil(math.log2(max(64 * m, 4096))))  # period n·h ≥ 64 half widths
    nu = np.arange(n // 2 + 1) / (n * h)  # cycles/px
    spectrum = circular_mtf(nu, float(lambda_n_px), 1.0)
    lsf = np.fft.irfft(spectrum, n)
    taps = np.concatenate([lsf[-m:], lsf[: m + 1]])
    taps = taps / taps.sum()
    if len(_AIRY_LSF_CACHE) > 64:
        _AIRY_LSF_CACHE.clear()
    _AIRY_LSF_CACHE[key] = taps
    return taps


def diffraction_esf(x, radius, normal, diffraction: Diffraction, half_width_px: float):
    """The ESF of disk(``radius``) ⊗ the channels' Airy pattern ⊗ unit-square pixel, across an edge
    with unit normal ``normal``, at signed distances ``x`` (px); exact (up to an affine map that
    the plateaus absorb, see the module docstring) for |x| ≤ ``half_width_px``.

    The disk enters as its exact mass per 0.01 px cell, the pixel as the overlap-weighted
    box taps of :func:`pixel_esf`, the Airy LSF as :func:`airy_lsf`; the ESF is the running sum."""
    from scipy.signal import fftconvolve

    h = GRID_STEP_PX
    r = max(float(radius), 0.0)
    a, b = abs(float(normal[0])), abs(float(normal[1]))
    j = int(math.ceil((r + h) / h))
    edges = (np.arange(-j, j + 2) - 0.5) * h  # cell edges of centres −j..j
    mass = np.diff(disk_esf(edges, r)) if r > 1e-9 else (np.arange(-j, j + 1) == 0).astype(np.float64)
    lsf = np.convolve(mass, np.convolve(_box_taps(a, h), _box_taps(b, h)))
    k_half = half_width_px + r + 0.5 * (a + b) + 1.0
    lsf = fftconvolve(lsf, diffraction.kernel(normal, k_half))
    centre = (len(lsf) - 1) // 2  # every factor is odd and centred
    esf = np.cumsum(lsf)
    grid = (np.arange(len(lsf)) - centre + 0.5) * h  # the running sum holds at the cells' right edges
    return np.interp(np.asarray(x, np.float64), grid, esf / esf[-1], left=0.0, right=1.0)


@dataclasses.dataclass
class EdgeFit:
    """Result of :func:`fit_edge`. Lengths in pixels.

    diameter_px: measured blur-disk extent across the edge, 2R (pixels).
    offset_px: fitted edge position along the normal relative to the given segment.
    angle_rad: fitted rotation of the edge relative to the given segment.
    lo, hi: the two plateau levels (image units). rms: RMS residual. n_pixels: pixels fitted.
    normal: unit inward normal (pixel frame) of the fitted edge.
    """

    diameter_px: float
    offset_px: float
    angle_rad: float
    lo: float
    hi: float
    rms: float
    n_pixels: int
    normal: tuple[float, float]
    ok: bool = True
    message: str = ""


def _strip(shape, a, b, inside, trim, w_in, w_out):
    """Pixel centres (N, 2) in a strip along segment a→b and their along/across coordinates."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.linalg.norm(b - a))
    t = (b - a) / length
    n = np.array([-t[1], t[0]])
    if np.dot(np.asarray(inside, np.float64) - a, n) < 0:
        n = -n
    h, w = shape
    pts = np.array(
        [a + t * trim - n * w_out, a + t * trim + n * w_in, b - t * trim - n * w_out, b - t * trim + n * w_in]
    )
    u0, v0 = np.floor(pts.min(axis=0)).astype(int)
    u1, v1 = np.ceil(pts.max(axis=0)).astype(int)
    u0, v0 = max(u0, 0), max(v0, 0)
    u1, v1 = min(u1, w - 1), min(v1, h - 1)
    if u1 < u0 or v1 < v0:
        return None
    vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    p = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)
    along = (p - a) @ t
    across = (p - a) @ n
    keep = (along >= trim) & (along <= length - trim) & (across >= -w_out) & (across <= w_in)
    return p[keep], along[keep], across[keep], t, n, length


def _fit(img, p, a, t, n, length, x0, diffraction=None, half_width_px=0.0):
    from scipy.optimize import least_squares

    values = img[p[:, 1].astype(int), p[:, 0].astype(int)]
    mid = a + t * (0.5 * length)
    rel = p - mid

    def model(q):
        lo, hi, off, ang, r = q
        c, s = math.cos(ang), math.sin(ang)
        nn = np.array([c * n[0] - s * n[1], s * n[0] + c * n[1]])
        x = rel @ nn - off
        if diffraction is not None:
            return lo + (hi - lo) * diffraction_esf(x, r, nn, diffraction, half_width_px), nn
        return lo + (hi - lo) * pixel_esf(x, r, nn), nn

    def resid(q):
        return model(q)[0] - values

    lo_b = [-np.inf, -np.inf, -np.inf, -0.1, 1e-3]
    hi_b = [np.inf, np.inf, np.inf, 0.1, np.inf]
    x0 = np.clip(x0, np.array(lo_b) + 1e-9, np.array(hi_b) - 1e-9)
    res = least_squares(resid, x0, bounds=(lo_b, hi_b), x_scale="jac", diff_step=1e-4)
    return res, model(res.x)[1], values


def fit_edge(image, a, b, inside, max_window_px: float = 60.0, diffraction: Diffraction | None = None) -> EdgeFit:
    """Fit the blur of one straight edge of a uniformly bright region.

    image: (H, W) or (H, W, C) linear image (channels are averaged).
    a, b: the edge's end points (OpenCV pixels: pixel (0,0) centred at (0,0)).
    inside: any point on the bright side (e.g. the target's centre).
    max_window_px: the first pass looks at most this far across the edge.
    diffraction: None fits a uniform disk ⊗ pixel (``diameter_px`` is then the whole blur's
    disk-equivalent diameter); a :class:`Diffraction` fits disk ⊗ Airy ⊗ pixel, and
    ``diameter_px`` is the geometric disk alone. The second pass's strip then reaches
    R + (the largest Airy diameter) + 5 px across.
    Returns an :class:`EdgeFit`; ``ok`` is False (with a message) when the strip is empty or
    too short, or the fit failed.
    """
    img = np.asarray(image, np.float64)
    if img.ndim == 3:
        img = img.mean(axis=2)
    length = float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float)))
    nan = EdgeFit(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, 0, (math.nan, math.nan), False)
    if not length > 8:
        return dataclasses.replace(nan, message=f"edge too short ({length:.1f} px)")
    w1 = min(0.45 * length, max_window_px)
    strip = _strip(img.shape, a, b, inside, 0.25 * length, w1, w1)
    if strip is None or len(strip[0]) < 20:
        return dataclasses.replace(nan, message="edge outside the image")
    p, along, across, t, n, length = strip
    vals = img[p[:, 1].astype(int), p[:, 0].astype(int)]
    lo0, hi0 = np.percentile(vals, 5), np.percentile(vals, 95)
    frac = np.mean((vals > lo0 + 0.1 * (hi0 - lo0)) & (vals < lo0 + 0.9 * (hi0 - lo0)))
    r0 = max(0.5, frac * 2 * w1 / 1.2)
    airy = 0.0 if diffraction is None else float(np.max(diffraction.airy_diameter_px(n)))
    if diffraction is not None:
        r0 = max(0.5, 0.5 * r0 - 0.25 * airy)
    res, nn, _ = _fit(img, p, a, t, n, length, np.array([lo0, hi0, 0.0, 0.0, r0]), diffraction, w1)
    r = float(res.x[4])
    trim = min(max(r + airy + 3.0, 2.0), 0.5 * length - 3.0)
    win = max(r + airy + 5.0, 6.0)
    strip = _strip(img.shape, a, b, inside, trim, win, win)
    if strip is None or len(strip[0]) < 20:
        return dataclasses.replace(
            nan, message=f"blur ({2 * r + airy:.1f} px) too large for this edge ({length:.0f} px)"
        )
    p, along, across, t, n, length = strip
    res, nn, values = _fit(img, p, a, t, n, length, res.x, diffraction, win)
    lo, hi, off, ang, r = (float(v) for v in res.x)
    rms = float(np.sqrt(np.mean(res.fun**2)))
    ok = bool(res.success) and hi > lo
    return EdgeFit(
        2 * r,
        off,
        ang,
        lo,
        hi,
        rms,
        int(len(values)),
        (float(nn[0]), float(nn[1])),
        ok,
        "" if ok else f"fit did not converge: {res.message}",
    )


def disk_equivalent_diameter_px(
    radius_px: float, normal, diffraction: Diffraction, edge_length_px: float, max_window_px: float = 60.0
) -> float:
    """What the plain disk fit (:func:`fit_edge` without ``diffraction``) reads on an exact,
    noise-free edge of disk(``radius_px``) ⊗ the Airy pattern ⊗ pixel: the model's total blur as a
    disk-equivalent diameter (px), to set beside the measured one.

    The same two passes on the ESF sampled every 0.05 px across the edge (a slanted edge's
    pixels sample the distance from it uniformly): the first ±min(0.45·edge length,
    ``max_window_px``), the second ±max(R₁ + 5, 6) px with R₁ the first pass's radius."""
    from scipy.optimize import least_squares

    airy = float(np.max(diffraction.airy_diameter_px(normal)))

    def fit(window, r_start):
        x = np.arange(-window, window + 1e-9, 0.05)
        y = diffraction_esf(x, radius_px, normal, diffraction, window)

        def resid(q):
            lo, hi, off, r = q
            return lo + (hi - lo) * pixel_esf(x - off, r, normal) - y

        res = least_squares(
            resid,
            [0.0, 1.0, 0.0, r_start],
            bounds=([-np.inf] * 3 + [1e-3], [np.inf] * 4),
            x_scale="jac",
            diff_step=1e-4,
        )
        return float(res.x[3])

    r1 = fit(min(0.45 * edge_length_px, max_window_px), max(radius_px + 0.3 * airy, 0.5))
    return 2.0 * fit(max(r1 + 5.0, 6.0), r1)


def predicted_radius_px(coc_m: float, normal, pixel_pitch_m) -> float:
    """Half-extent (px) across an edge with unit normal ``normal`` (pixel frame) of a blur disk
    of diameter ``coc_m`` (metres, on the sensor) for pixels of pitch (p_x, p_y) metres."""
    px, py = pixel_pitch_m
    return 0.5 * coc_m * math.hypot(normal[0] / px, normal[1] / py)
