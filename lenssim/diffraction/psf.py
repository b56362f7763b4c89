"""Fraunhofer PSFs of a circular or N-blade polygonal aperture, as transfer functions on a pixel grid.

Model (Goodman, *Introduction to Fourier Optics*, 3rd ed., §6.3): an aberration-free system with a
pupil P of diameter D at distance z′ from the sensor has the incoherent PSF |FT P|² (scaled by
λz′) and the OTF = the normalised autocorrelation of P at the shift λz′·ν, ν in cycles/m on the
sensor. Its cut-off is ν_c = 1/(λN), N = z′/D the working f-number. The circle's OTF is
:func:`lenssim.diffraction.optics.circular_mtf`; a polygon's is the autocorrelation of the
rasterised pupil (:func:`polygon_otf_table`, FFT, 512² cells: error ~1e-3).

Why transfer functions and not a sampled kernel: the Airy irradiance falls as r⁻³, so the energy
outside radius r falls only as 2λN/(π²r) — keeping the truncated energy below 1e-4 needs a kernel
of radius ≈ 2000·λN, larger than most frames. The OTF instead has compact support, so the exact
PSF (no truncation at all) is applied in the frequency domain:

- **box integration over each pixel** (the pixel integrates the irradiance over its area) is the
  factor sinc(p_x ν_x)·sinc(p_y ν_y) (np.sinc, sin(πx)/(πx));
- **sampling at the pixel centres** folds the spectrum: the discrete kernel's spectrum is
  T(ν) = Σ_m OTF(ν + m/p)·sinc(p_x ν_x + m_x)·sinc(p_y ν_y + m_y) (Poisson summation), a
  finite sum because the OTF vanishes beyond ν_c (:func:`transfer_function`). T(0) = 1 exactly:
  the kernel sums to 1 and flux is kept.

Aperture convention (as :meth:`lenssim.rendering.raygen.LenssimSensor._aperture_point` samples the thin
lens and :func:`lenssim.lenssystem.trace.inside_stop` clips the stop): a regular polygon of
circumradius D/2 with vertices at angles rotation + k·2π/N in the camera frame (x right, y down,
angle from +x towards +y). Image rows are y and columns x, so the PSF array's axis 0 is y. The
PSF is point-symmetric (the OTF of a real pupil is real and even), so the sensor's inversion of
the image does not turn it. Its spikes run along the normals of the blade edges, at the angles
rotation + π/N + k·2π/N and their opposites: N spikes for an even N, 2N for an odd one.

Units: SI (metres, cycles/m); ``*_px`` in pixels of the image the PSF is applied to.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import cast

import numpy as np

from lenssim.diffraction import optics

#: Pupil cells across the polygon's circumdiameter in :func:`polygon_otf_table`.
POLYGON_CELLS = 256
#: Sub-samples per cell and axis for the pupil's area coverage.
POLYGON_SUBSAMPLES = 4
#: Samples of a radial OTF table (over 0..ν_max).
RADIAL_SAMPLES = 8192


@dataclasses.dataclass(frozen=True)
class Aperture:
    """The aperture's shape: blades 0 (a circle) or ≥ 3 (regular polygon); rotation_rad: the first
    vertex's angle in the camera frame (from +x towards +y)."""

    blades: int = 0
    rotation_rad: float = 0.0

    @property
    def is_circle(self) -> bool:
        return self.blades < 3


@dataclasses.dataclass(frozen=True)
class ChannelSpectrum:
    """The wavelengths (m, > 0) that one image channel's PSF integrates and their weights (≥ 0,
    normalised here); one wavelength with weight 1 is a monochromatic PSF. band_m: (lo, hi) of
    the band, or None."""

    wavelengths_m: tuple
    weights: tuple
    band_m: tuple | None = None

    @property
    def normalised_weights(self) -> np.ndarray:
        w = np.asarray(self.weights, np.float64)
        s = w.sum()
        return w / s if s > 0 else np.full(len(w), 1.0 / len(w))

    @property
    def mean_wavelength_m(self) -> float:
        """The weighted mean wavelength (m): the one the analytic figures are quoted at."""
        return float(np.dot(self.normalised_weights, self.wavelengths_m))

    @property
    def max_wavelength_m(self) -> float:
        return float(max(self.wavelengths_m))


def polygon_vertices(blades: int, rotation_rad: float = 0.0, circumradius: float = 1.0) -> np.ndarray:
    """(blades, 2) vertices (x, y) of the regular polygon, camera-frame angles rotation + k·2π/N."""
    a = rotation_rad + 2.0 * math.pi * np.arange(blades) / blades
    return circumradius * np.stack([np.cos(a), np.sin(a)], -1)


def inside_polygon(x, y, blades: int, rotation_rad: float = 0.0, circumradius: float = 1.0):
    """Whether (x, y) lies inside the regular polygon (the rule of lenssystem.trace.inside_stop)."""
    sector = 2.0 * math.pi / blades
    phi = np.arctan2(y, x) - rotation_rad
    phi = np.mod(phi, sector) - 0.5 * sector
    return np.hypot(x, y) * np.cos(phi) <= circumradius * math.cos(math.pi / blades)


def pupil_coverage(aperture: Aperture, cells: int = POLYGON_CELLS, subsamples: int = POLYGON_SUBSAMPLES) -> np.ndarray:
    """(cells, cells) fraction of each pupil cell inside the aperture, over [-1, 1]² in units of the
    circumradius (axis 0 = y); cell centres at -1 + (i + ½)·2/cells."""
    n = cells * subsamples
    c = -1.0 + (np.arange(n) + 0.5) * 2.0 / n
    x, y = np.meshgrid(c, c)
    if aperture.is_circle:
        inside = x * x + y * y <= 1.0
    else:
        inside = inside_polygon(x, y, aperture.blades, aperture.rotation_rad)
    return inside.reshape(cells, subsamples, cells, subsamples).mean(axis=(1, 3))


def polygon_otf_table(aperture: Aperture, cells: int = POLYGON_CELLS) -> np.ndarray:
    """The aperture's OTF (normalised autocorrelation of the pupil) on a (2·cells, 2·cells) grid:
    entry [cells + j, cells + i] is the OTF at the shift (i, j)·D/cells, i.e. at the sensor
    frequency ν = (i, j)/cells · ν_c with ν_c = 1/(λN). Real, 1 at the centre, 0 beyond ν_c.
    Cached per (aperture, cells) (the channels of a frame share one; read-only)."""
    return _polygon_otf_table(aperture, int(cells))


@functools.lru_cache(maxsize=8)
def _polygon_otf_table(aperture: Aperture, cells: int) -> np.ndarray:
    from scipy import fft

    p = np.zeros((2 * cells, 2 * cells))
    p[:cells, :cells] = pupil_coverage(aperture, cells)
    spec = fft.rfft2(p)
    auto = fft.irfft2(spec * np.conj(spec), s=p.shape)
    auto = np.clip(np.fft.fftshift(auto) / max(float((p * p).sum()), 1e-300), 0.0, None)
    auto.setflags(write=False)
    return auto


class OTF:
    """A channel's OTF (band-integrated when its spectrum has several wavelengths), callable on
    sensor frequencies (cycles/m): ``otf(nu_x, nu_y)`` broadcasts; ``support`` (cycles/m) is the
    radius beyond which it is 0. ``f_number``: the working f-number N."""

    def __init__(self, aperture: Aperture, spectrum: ChannelSpectrum, f_number: float):
        self.aperture, self.spectrum, self.f_number = aperture, spectrum, float(f_number)
        lam = np.asarray(spectrum.wavelengths_m, np.float64)
        w = spectrum.normalised_weights
        self.support = float(optics.cutoff_frequency(lam.min(), f_number))
        self._radial: tuple[np.ndarray, np.ndarray] | None  # (ρ, MTF(ρ)) of a circle, else None
        if aperture.is_circle:
            rho = np.linspace(0.0, self.support, RADIAL_SAMPLES)
            # one term per wavelength (at least one): an array, not sum()'s 0 of an empty sum
            mtf = cast(
                np.ndarray, sum(wi * optics.circular_mtf(rho, li, f_number) for wi, li in zip(w, lam, strict=True))
            )
            self._radial = rho, mtf
            self._table = None
        else:
            from scipy import ndimage

            base = polygon_otf_table(aperture)
            cells = base.shape[0] // 2
            # band table over ν in units of the support: index cells + k ↔ ν = k/cells · support;
            # the OTF at λ is base at ν·λN (units of D), i.e. at index cells + k·(λ/λ_min)
            k = np.arange(2 * cells) - cells
            table = np.zeros_like(base) if lam.size > 1 else base  # one wavelength: the base table itself
            for wi, li in zip(w, lam, strict=True) if lam.size > 1 else ():
                s = li / lam.min()
                jj, ii = np.meshgrid(k * s + cells, k * s + cells, indexing="ij")
                table += wi * ndimage.map_coordinates(base, [jj, ii], order=1, mode="constant", cval=0.0)
            self._table, self._cells, self._radial = table, cells, None

    def __call__(self, nu_x, nu_y):
        nu_x, nu_y = np.asarray(nu_x, np.float64), np.asarray(nu_y, np.float64)
        if self._radial is not None:
            rho, values = self._radial
            return np.interp(np.hypot(nu_x, nu_y), rho, values, right=0.0)
        from scipy import ndimage

        c = self._cells
        ii = np.broadcast_to(nu_x / self.support * c + c, np.broadcast_shapes(nu_x.shape, nu_y.shape))
        jj = np.broadcast_to(nu_y / self.support * c + c, ii.shape)
        return ndimage.map_coordinates(self._table, [jj, ii], order=1, mode="constant", cval=0.0)

    def on_grid(self, nu_x, nu_y) -> np.ndarray:
        """The OTF on the tensor grid of the 1-D frequencies ``nu_x``, ``nu_y`` (cycles/m):
        (len(nu_y), len(nu_x)) float32, the values of ``self(nu_x[None, :], nu_y[:, None])`` to
        float32 rounding, computed without a float64 frame-sized temporary. The circle: one
        float32 lookup of the same uniform radial table (linear, as np.interp; 0 beyond the
        support). The polygon: the same bilinear interpolation of the table, which on a tensor
        grid is separable: W_y · table · W_xᵀ with W the 1-D linear-interpolation weights
        (restricted to the table rows/columns the grid touches)."""
        nu_x, nu_y = np.asarray(nu_x, np.float64).ravel(), np.asarray(nu_y, np.float64).ravel()
        if self._radial is not None:
            rho, values = self._radial
            n = rho.size
            inv_step = (n - 1) / float(rho[-1])
            pos = _grid_radius(nu_x, nu_y) * np.float32(inv_step)  # fractional table index (float32)
            # the table extended by zeros to the grid's largest radius (beyond the support: 0, and
            # the last sample, at the support, is 0); linear between the samples as np.interp
            top = int(math.sqrt(float(np.max(nu_x**2)) + float(np.max(nu_y**2))) * inv_step * (1 + 1e-6)) + 2
            vals = np.zeros(max(n, top) + 1)
            vals[:n] = values
            slope = np.diff(vals).astype(np.float32)
            vals = vals[:-1].astype(np.float32)
            i = pos.astype(np.int32)
            np.subtract(pos, i, out=pos)
            out = np.take(slope, i)
            out *= pos
            out += np.take(vals, i)
            return out
        assert self._table is not None  # a polygon's table (a circle returned above)
        c = self._cells
        wy, y0 = _linear_weights(nu_y / self.support * c + c, 2 * c)
        wx, x0 = _linear_weights(nu_x / self.support * c + c, 2 * c)
        sub = self._table[y0 : y0 + wy.shape[1], x0 : x0 + wx.shape[1]]
        return np.asarray(wy @ sub, np.float32) @ np.asarray(wx.T, np.float32)


_RADIUS_CACHE: list = []  # [((nu_x bytes, nu_y bytes), radius grid)]: the latest grid's


def _grid_radius(nu_x: np.ndarray, nu_y: np.ndarray) -> np.ndarray:
    """hypot(ν_x, ν_y) on the tensor grid, (len(nu_y), len(nu_x)) float32, read-only; the latest
    grid's is kept (a frame's channels share it)."""
    key = (nu_x.tobytes(), nu_y.tobytes())
    if _RADIUS_CACHE and _RADIUS_CACHE[0][0] == key:
        return _RADIUS_CACHE[0][1]
    r = np.add(np.square(nu_y).astype(np.float32)[:, None], np.square(nu_x).astype(np.float32)[None, :])
    np.sqrt(r, out=r)
    r.setflags(write=False)
    _RADIUS_CACHE[:] = [(key, r)]
    return r


def _linear_weights(pos: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """(weights (len(pos), k), first index) of linear interpolation at the fractional indices
    ``pos`` into n samples, as ndimage.map_coordinates(order=1, mode="constant", cval=0): 0 outside
    [0, n − 1]; k: the samples the positions touch."""
    inside = (pos >= 0.0) & (pos <= n - 1)
    if not inside.any():
        return np.zeros((pos.size, 1)), 0
    i = np.minimum(np.floor(np.where(inside, pos, 0.0)).astype(np.int64), n - 2)
    lo, hi = int(i[inside].min()), int(i[inside].max()) + 2
    w = np.zeros((pos.size, hi - lo))
    rows = np.nonzero(inside)[0]
    frac = pos[rows] - i[rows]
    w[rows, i[rows] - lo] = 1.0 - frac
    w[rows, i[rows] - lo + 1] += frac
    return w, lo


#: Nodes per half band of the coarse grid :func:`transfer_function` interpolates from.
COARSE_NODES = 257


def _interpolation_matrix(nodes: np.ndarray, at: np.ndarray) -> np.ndarray:
    """(len(at), len(nodes)) linear-interpolation weights on the regular ``nodes``."""
    step = nodes[1] - nodes[0]
    pos = np.clip((at - nodes[0]) / step, 0.0, len(nodes) - 1.000001)
    i = np.floor(pos).astype(int)
    frac = pos - i
    out = np.zeros((len(at), len(nodes)))
    rows = np.arange(len(at))
    out[rows, i] = 1.0 - frac
    out[rows, i + 1] += frac
    return out


#: At most this many OTF evaluations (nodes × aliases) for a coarse grid.
ALIAS_BUDGET = 6_000_000


def _aliases(otf, pitch_m) -> int:
    nu_c = otf.support
    return (2 * int(math.ceil(nu_c * pitch_m[0] + 0.5)) + 1) * (2 * int(math.ceil(nu_c * pitch_m[1] + 0.5)) + 1)


def _coarse_axis(nu: np.ndarray, pitch: float, nodes: int) -> np.ndarray:
    """Regular nodes covering ``nu`` (within ±1/(2p)), 0 among them, ``nodes`` per half band."""
    half = 0.5 / pitch
    lo = -half if nu.min() < 0 else 0.0
    return np.linspace(lo, half, nodes if lo == 0.0 else 2 * nodes - 1)


def transfer_function(otf, nu_x, nu_y, pitch_m, pixel_integrate: bool = True) -> np.ndarray:
    """:func:`transfer_function_exact` at the grid frequencies; on a grid larger than the coarse one
    (COARSE_NODES per half band, ν = 0 a node) it is evaluated there and interpolated
    (bilinear; T(0) = 1 stays exact). T is the spectrum of the kernel alone (not of the frame),
    smooth on the scale of 1/(pixel pitch × the PSF's core in px), so a frame's fine grid adds
    nothing but cost — one alias costs a whole grid, and there are ~(2 p/(λN) + 3)² of them."""
    nu_x, nu_y = np.asarray(nu_x, np.float64), np.asarray(nu_y, np.float64)
    # nodes per half band: COARSE_NODES, fewer when the PSF is much smaller than a pixel (many
    # aliases; its spectrum is then smoother still), at least 65
    nodes = int(max(65, min(COARSE_NODES, math.sqrt(ALIAS_BUDGET / (2.0 * _aliases(otf, pitch_m))))))
    if nu_x.size * nu_y.size <= 2 * nodes * nodes:
        return transfer_function_exact(otf, nu_x, nu_y, pitch_m, pixel_integrate)
    cx, cy = _coarse_axis(nu_x, float(pitch_m[0]), nodes), _coarse_axis(nu_y, float(pitch_m[1]), nodes)
    coarse = transfer_function_exact(otf, cx, cy, pitch_m, pixel_integrate)
    return _interpolation_matrix(cy, nu_y) @ coarse @ _interpolation_matrix(cx, nu_x).T


def transfer_function_exact(otf, nu_x, nu_y, pitch_m, pixel_integrate: bool = True) -> np.ndarray:
    """The discrete kernel's spectrum T (real, (len(nu_y), len(nu_x)), float64) at the grid
    frequencies ``nu_x``, ``nu_y`` (1-D, cycles/m, within ±1/(2p)) of an image with pixel pitch
    ``pitch_m`` = (p_x, p_y) (m): Σ_m OTF(ν + m/p)·sinc(p_x ν_x + m_x)·sinc(p_y ν_y + m_y), the
    folded spectrum of the PSF box-integrated over each pixel and sampled at the pixel centres
    (``pixel_integrate=False``: point-sampled, no sinc). Only the aliases inside the OTF's support
    are evaluated (each on its own sub-block)."""
    nu_x, nu_y = np.asarray(nu_x, np.float64), np.asarray(nu_y, np.float64)
    px, py = float(pitch_m[0]), float(pitch_m[1])
    out = np.zeros((nu_y.size, nu_x.size))
    nu_c = otf.support
    mx_max, my_max = int(math.ceil(nu_c * px + 0.5)), int(math.ceil(nu_c * py + 0.5))
    for mx in range(-mx_max, mx_max + 1):
        ux = nu_x + mx / px
        ix = np.nonzero(np.abs(ux) < nu_c)[0]
        if ix.size == 0:
            continue
        sx = np.sinc(px * nu_x[ix] + mx) if pixel_integrate else np.ones(ix.size)
        for my in range(-my_max, my_max + 1):
            uy = nu_y + my / py
            iy = np.nonzero(np.abs(uy) < nu_c)[0]
            if iy.size == 0:
                continue
            sy = np.sinc(py * nu_y[iy] + my) if pixel_integrate else np.ones(iy.size)
            block = otf(ux[ix][None, :], uy[iy][:, None]) * (sy[:, None] * sx[None, :])
            if iy[-1] - iy[0] == iy.size - 1 and ix[-1] - ix[0] == ix.size - 1:  # contiguous: a slice
                out[iy[0] : iy[-1] + 1, ix[0] : ix[-1] + 1] += block
            else:
                out[np.ix_(iy, ix)] += block
    return out


def image_transfer(otf, nu_x, nu_y) -> np.ndarray:
    """The spectrum (real, (len(nu_y), len(nu_x)), float32 for :class:`OTF`) the stage multiplies a *rendered* image
    by: the OTF itself at the grid frequencies (1-D, cycles/m, within ±1/(2p)), with no pixel sinc
    and no aliases folded in.

    The render has already integrated each pixel over its square (Mitsuba's box filter), so the
    frame is (scene ⊗ box) sampled; the optics add the PSF, (scene ⊗ PSF ⊗ box) sampled. Its
    spectrum inside the band is the render's times OTF(ν), exactly where the render is band-limited
    (a defocus disk, the PSF itself beyond λN ≈ 2 px) — the kernel is the PSF alone. Multiplying by
    :func:`transfer_function` (the PSF box-integrated again) would blur by a second pixel box:
    +1/12 px² of variance per axis, measured as +6.9 % of a 2 px defocus disk at f/8 on 4 µm
    pixels (tests/dof/test_dof_diffraction_study.py). What the render aliased above the band
    (a sharp edge's content) no filter applied afterwards can blur as the optics would: render
    supersampled (warp mode) where that matters."""
    return otf_on_grid(otf, nu_x, nu_y)


def otf_on_grid(otf, nu_x, nu_y) -> np.ndarray:
    """``otf`` on the tensor grid of the 1-D ``nu_x``, ``nu_y`` (cycles/m): (len(nu_y), len(nu_x)),
    float32 through :meth:`OTF.on_grid` where the model has it, else ``otf(nu_x[None, :], nu_y[:, None])``."""
    on_grid = getattr(otf, "on_grid", None)
    if on_grid is not None:
        return on_grid(nu_x, nu_y)
    nu_x, nu_y = np.asarray(nu_x, np.float64), np.asarray(nu_y, np.float64)
    return np.asarray(otf(nu_x[None, :], nu_y[:, None]))


def psf_array(otf, pitch_m, radius_px: int, pixel_integrate: bool = True) -> np.ndarray:
    """The applied PSF, (2r + 1, 2r + 1) float64 centred on pixel (r, r), axis 0 = y: the inverse
    DFT of :func:`transfer_function` on a grid of at least 4r + 1 px (the tail beyond it folds in:
    at most the energy outside 2r px, a few 1e-3 of a ring-free far halo)."""
    from scipy import fft

    r = int(radius_px)
    m = fft.next_fast_len(max(4 * r + 1, 64))
    t = transfer_function(otf, np.fft.fftfreq(m, pitch_m[0]), np.fft.fftfreq(m, pitch_m[1]), pitch_m, pixel_integrate)
    k = np.fft.fftshift(np.real(np.fft.ifft2(t)))
    c = m // 2
    return k[c - r : c + r + 1, c - r : c + r + 1]


def fine_psf(otf, step_m: float, radius_m: float, pitch_m=None):
    """The PSF sampled finely (spacing ``step_m`` m, radius ``radius_m``): optical (pitch_m None)
    or box-integrated over a pixel of ``pitch_m`` (p_x, p_y) — the applied PSF between the pixel
    centres. Returns (psf (n, n) normalised to the sum 1 × step², coordinates (n,) m). The step
    must resolve the cut-off: step ≤ 1/(2·support) (checked)."""
    from scipy import fft

    if step_m > 0.5 / otf.support * (1 + 1e-9):
        raise ValueError("fine_psf: step_m must be <= 1/(2 support)")
    n = fft.next_fast_len(int(math.ceil(4 * radius_m / step_m)) + 1)
    nu = np.fft.fftfreq(n, step_m)
    t = np.asarray(otf_on_grid(otf, nu, nu), np.float64)
    if pitch_m is not None:
        t = t * np.sinc(pitch_m[0] * nu)[None, :] * np.sinc(pitch_m[1] * nu)[:, None]
    k = np.fft.fftshift(np.real(np.fft.ifft2(t)))
    x = (np.arange(n) - n // 2) * step_m
    keep = np.abs(x) <= radius_m
    return k[np.ix_(keep, keep)] / (step_m * step_m), x[keep]


def radial_profile(image, coords_m, bins: int | None = None):
    """Azimuthal mean of a centred (n, n) array with sample coordinates ``coords_m`` (both axes):
    (radii (m), mean values), in rings one sample wide."""
    step = float(coords_m[1] - coords_m[0])
    x, y = np.meshgrid(coords_m, coords_m)
    r = np.hypot(x, y)
    idx = np.rint(r / step).astype(int)
    nb = idx.max() + 1 if bins is None else bins
    sums = np.bincount(idx.ravel(), image.ravel(), minlength=nb)[:nb]
    counts = np.bincount(idx.ravel(), minlength=nb)[:nb]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.arange(nb) * step, sums / np.maximum(counts, 1)


def measure(otf, pitch_m) -> dict:
    """FWHM and first minimum (m) of the PSF, optical and box-integrated over a pixel of
    ``pitch_m``: measured on fine samples (λN/24 apart; coarser, to ~1000² samples, for a pixel
    much larger than the PSF) of the same OTF the stage applies.
    FWHM: the diameter of the circle with the area above half the peak (the Airy FWHM for the
    circle); first minimum: of the azimuthal-mean radial profile (the first dark ring, 1.22 λN
    for the circle; a box-integrated PSF's first minimum is shallower and a little further out)."""
    lam_n = 1.0 / otf.support
    out = {}
    for name, p in (("optical", None), ("pixel", pitch_m)):
        radius = 4.0 * lam_n + (0.0 if p is None else 2.0 * max(p))
        # λN/24 apart, or coarser for pixels much larger than the PSF (at most ~1000² samples;
        # never beyond the cut-off's Nyquist step)
        step = min(max(lam_n / 24.0, radius / 256.0), 0.45 / otf.support)
        psf, x = fine_psf(otf, step, radius, p)
        peak = psf.max()
        area = float((psf >= 0.5 * peak).sum()) * step * step
        rr, prof = radial_profile(psf, x)
        rr, prof = rr[rr <= radius], prof[rr <= radius]
        interior = np.nonzero((prof[1:-1] <= prof[:-2]) & (prof[1:-1] < prof[2:]))[0]
        first_min = float("nan")
        if interior.size:  # the parabola through the smallest sample and its neighbours
            i = interior[0] + 1
            a, b, c = prof[i - 1], prof[i], prof[i + 1]
            den = a - 2.0 * b + c
            first_min = float(rr[i] + (0.5 * (a - c) / den * step if den > 0 else 0.0))
        out[name] = {"fwhm_m": 2.0 * math.sqrt(area / math.pi), "first_minimum_m": first_min}
    return out
