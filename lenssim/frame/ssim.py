"""The structural similarity (SSIM) of a frame and a target, and its derivatives with respect to the
frame: ``lenssim.grad``'s and ``lenssim.fit``'s ``loss="ssim"`` (1 − the mean SSIM).

SSIM as Wang, Bovik, Sheikh and Simoncelli define it ("Image quality assessment: from error
visibility to structural similarity", IEEE TIP 13(4), 2004, eq. 13), with their Gaussian window
(σ = 1.5 px) and constants C1 = (0.01·L)², C2 = (0.03·L)², L the data range, per pixel i:

    S_i = (2·μx·μy + C1)(2·σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2))

μ, σ² and σxy the window's weighted means, variances and covariance (the population ones: weights
summing to 1). Scikit-image's ``structural_similarity(gaussian_weights=True, sigma=1.5,
use_sample_covariance=False)`` is this SSIM: the same window (truncated at 3.5σ, 11 × 11 px), the
mean taken over the pixels whose window lies inside the image (a border of 5 px left out), each
channel's mean averaged (``tests/core/test_ssim.py`` checks it to 1e-10). L is the target's range
(max − min) unless given.

The derivatives are exact (no differences): with A1 = 2μxμy + C1, A2 = 2σxy + C2, B1 = μx² + μy²
+ C1, B2 = σx² + σy² + C2, S_i depends on the frame x through μx, E[x²] and E[xy] of its window:

    ∂S/∂μx = S·(2μy/A1 − 2μx/B1 + 2μx/B2 − 2μy/A2),  ∂S/∂E[x²] = −S/B2,  ∂S/∂E[xy] = 2S/A2

so a change dx of the frame changes S_i by those times G*dx, G*(2x·dx) and G*(y·dx)
(:func:`ssim_change`), and the mean SSIM's gradient is G*α + 2x·(G*β) + y·(G*γ) over the number of
pixels, α, β, γ those partials zero outside the interior (:func:`ssim_gradient`; G is symmetric and
zero-padded, so it is its own adjoint).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: The Gaussian window's σ (px) and its truncation (σ's): an 11 × 11 window.
SIGMA_PX = 1.5
TRUNCATE = 3.5
RADIUS_PX = int(TRUNCATE * SIGMA_PX + 0.5)
K1, K2 = 0.01, 0.03


def _window(image: np.ndarray) -> np.ndarray:
    """The window's weighted mean of each pixel's neighbourhood ((H, W, C), zero outside the image)."""
    from scipy.ndimage import gaussian_filter

    return gaussian_filter(image, sigma=(SIGMA_PX, SIGMA_PX, 0.0), truncate=TRUNCATE, mode="constant", cval=0.0)


def _interior(shape: tuple[int, ...]) -> tuple[slice, slice]:
    """The pixels whose window lies inside an image of ``shape`` (H, W, …)."""
    r = RADIUS_PX
    if shape[0] <= 2 * r or shape[1] <= 2 * r:
        raise ValueError(f"ssim: the image is {shape[1]}x{shape[0]}; the SSIM needs more than {2 * r} px each way")
    return slice(r, shape[0] - r), slice(r, shape[1] - r)


@dataclasses.dataclass(frozen=True)
class SSIMMap:
    """S per interior pixel and channel (h, w, C), and its partials α = ∂S/∂μx, β = ∂S/∂E[x²],
    γ = ∂S/∂E[xy] there; ``target``: y (H, W, C)."""

    value: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    target: np.ndarray

    @property
    def mean(self) -> float:
        """The mean SSIM: each channel's mean over the interior, averaged."""
        return float(self.value.mean())


def ssim_map(frame, target, data_range: float | None = None) -> SSIMMap:
    """The SSIM of ``frame`` and ``target`` ((H, W) or (H, W, C), the same shape) per interior
    pixel, in float64; ``data_range`` L (default: the target's max − min, 1 for a flat target)."""
    x, y = _planes(frame), _planes(target)
    if x.shape != y.shape:
        raise ValueError(f"ssim: the frame is {x.shape}, the target {y.shape}")
    inside = _interior(x.shape)
    L = float(y.max() - y.min()) if data_range is None else float(data_range)
    if not L > 0:
        L = 1.0
    c1, c2 = (K1 * L) ** 2, (K2 * L) ** 2
    mx, my = _window(x)[inside], _window(y)[inside]
    vx = _window(x * x)[inside] - mx * mx
    vy = _window(y * y)[inside] - my * my
    cxy = _window(x * y)[inside] - mx * my
    a1, a2 = 2 * mx * my + c1, 2 * cxy + c2
    b1, b2 = mx * mx + my * my + c1, vx + vy + c2
    s = a1 * a2 / (b1 * b2)
    alpha = s * (2 * my / a1 - 2 * mx / b1 + 2 * mx / b2 - 2 * my / a2)
    return SSIMMap(s, alpha, -s / b2, 2 * s / a2, y)


def _planes(image) -> np.ndarray:
    a = np.asarray(image, np.float64)
    return a[..., None] if a.ndim == 2 else a


def ssim_change(m: SSIMMap, frame, change) -> np.ndarray:
    """dS (h, w, C): the first-order change of the SSIM map ``m`` (of ``frame``) when the frame
    changes by ``change`` (its shape): a Jacobian column of the map."""
    x, dx = _planes(frame), _planes(change)
    inside = _interior(x.shape)
    return (
        m.alpha * _window(dx)[inside] + m.beta * _window(2 * x * dx)[inside] + m.gamma * _window(m.target * dx)[inside]
    )


def ssim_gradient(m: SSIMMap, frame) -> np.ndarray:
    """∂(mean SSIM)/∂frame, (H, W, C) float64: the adjoint of :func:`ssim_change` applied to the
    mean's weights (1 over the interior pixels and channels)."""
    x = _planes(frame)
    inside = _interior(x.shape)
    n = m.value.size

    def spread(partial):
        full = np.zeros_like(x)
        full[inside] = partial / n
        return _window(full)

    return spread(m.alpha) + 2 * x * spread(m.beta) + m.target * spread(m.gamma)
