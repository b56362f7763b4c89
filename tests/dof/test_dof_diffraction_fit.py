"""The ESF fit with diffraction on synthetic slanted edges: disk ⊗ Airy ⊗ pixel.

Independent reference: the Airy line-spread function by direct quadrature of the Airy
irradiance (2·J1(v)/v)² over lines (not through the MTF, which the fit uses), cut at ±100 px;
the defocus disk added by Gauss–Legendre quadrature over its chord profile (2/π)·cos²θ; each
pixel integrated over 16×16 sub-pixel positions; three channels with different λN. The fit's
geometric diameter must come back within 0.1 % (measured: ≤ 0.03 %), and a target in focus
(no geometric blur) must fit < 0.1 px. The plain disk fit of the same edges (the study's
"measured total") is reported in the module docstring of lenssim.dof.measure: a pure Airy
pattern is a disk of 1.5–1.85 λN.
"""

import math

import numpy as np
import pytest
from scipy.special import j1

from lenssim.dof import measure

PITCH_M = 4e-6
_ESF_CACHE: dict = {}


def airy_esf_reference(lam_n_px, x_max=100.0, dx=0.05):
    """Airy ESF by direct quadrature: LSF(x) = ∫ I(√(x² + y²)) dy (|y| ≤ x_max by the trapezoid rule,
    beyond by the asymptote), then a running sum."""
    x = np.arange(0, x_max + dx / 2, dx)
    dy = 0.02 * lam_n_px
    y = np.arange(0, x_max + dy / 2, dy)
    lsf = np.empty_like(x)
    for i in range(0, len(x), 200):
        v = np.pi * np.hypot(x[i : i + 200, None], y[None, :]) / lam_n_px
        v = np.where(v == 0, 1e-12, v)
        irr = (2 * j1(v) / v) ** 2
        lsf[i : i + 200] = 2 * (irr.sum(axis=1) - 0.5 * irr[:, 0] - 0.5 * irr[:, -1]) * dy
    # beyond |y| = x_max the asymptote (2J1(v)/v)² → 4/(πv³) (cos² averaged), integrated exactly
    big_y = y[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tail = np.where(x > 0, (1 - big_y / np.hypot(x, big_y)) / x**2, 0.5 / big_y**2)
    lsf += 2 * 4 * lam_n_px**3 / np.pi**4 * tail
    xs = np.concatenate([-x[:0:-1], x])
    ls = np.concatenate([lsf[:0:-1], lsf])
    esf = np.concatenate([[0.0], np.cumsum(0.5 * (ls[1:] + ls[:-1]) * dx)])
    return xs, esf / esf[-1]


def total_esf_table(lam_n_px, radius):
    """ESF of disk(radius) ⊗ Airy(λN) on a 0.005 px grid over ±99 px."""
    key = (lam_n_px, radius)
    if key not in _ESF_CACHE:
        xs, e = airy_esf_reference(lam_n_px)
        g = np.arange(-99.0, 99.0, 0.005)
        if radius == 0:
            out = np.interp(g, xs, e, 0, 1)
        else:
            th, w = np.polynomial.legendre.leggauss(96)
            th, w = th * np.pi / 2, w * np.pi / 2
            out = sum(
                wi * (2 / np.pi) * math.cos(ti) ** 2 * np.interp(g - radius * math.sin(ti), xs, e, 0, 1)
                for ti, wi in zip(th, w, strict=True)
            )
        _ESF_CACHE[key] = (g, out)
    return _ESF_CACHE[key]


def synthetic_edge(size, a, b, inside, radius, lam_n_px_per_channel, sub=16, lo=0.05, hi=1.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([-t[1], t[0]])
    if np.dot(np.asarray(inside, float) - a, n) < 0:
        n = -n
    vv, uu = np.mgrid[0:size, 0:size].astype(float)
    offs = (np.arange(sub) + 0.5) / sub - 0.5
    img = np.zeros((size, size, len(lam_n_px_per_channel)))
    for c, lam in enumerate(lam_n_px_per_channel):
        g, e = total_esf_table(lam, radius)
        acc = np.zeros((size, size))
        for dy in offs:
            for dx in offs:
                acc += np.interp((uu + dx - a[0]) * n[0] + (vv + dy - a[1]) * n[1], g, e, 0, 1)
        img[..., c] = lo + (hi - lo) * acc / sub**2
    return img


def edge(angle_deg=5.0):
    th = math.radians(angle_deg)
    a = np.array([45.0, 10.0])
    b = a + 80 * np.array([math.sin(th), math.cos(th)])
    inside = (a + b) / 2 + 30 * np.array([math.cos(th), -math.sin(th)])
    return a, b, inside


@pytest.mark.parametrize("diameter,lam_n_px", [(2.0, 2.0), (4.0, 1.0), (8.0, 2.0), (12.0, 3.0)])
def test_fit_recovers_the_geometric_diameter_under_diffraction(diameter, lam_n_px):
    a, b, inside = edge()
    lams = (1.1 * lam_n_px, lam_n_px, 0.85 * lam_n_px)  # R, G, B
    img = synthetic_edge(100, a, b, inside, diameter / 2, lams)
    dif = measure.Diffraction(tuple(lam * PITCH_M for lam in lams), (PITCH_M, PITCH_M))
    fit = measure.fit_edge(img, a, b, inside, diffraction=dif)
    assert fit.ok
    assert fit.diameter_px == pytest.approx(diameter, rel=1e-3)
    assert abs(fit.offset_px) < 0.01 and abs(fit.angle_rad) < 1e-3
    assert fit.rms < 1e-4  # the model is the image (the plain disk model leaves ~7e-3)
    plain = measure.fit_edge(img, a, b, inside)
    assert plain.ok and plain.diameter_px > diameter + 0.5  # without the Airy term the blur reads larger


def test_in_focus_edge_fits_no_geometric_blur():
    a, b, inside = edge()
    lams = (2.2, 2.0, 1.7)
    img = synthetic_edge(100, a, b, inside, 0.0, lams)
    fit = measure.fit_edge(
        img, a, b, inside, diffraction=measure.Diffraction(tuple(lam * PITCH_M for lam in lams), (PITCH_M, PITCH_M))
    )
    # a disk of diameter D adds only D²/16 px² of variance: 0.1 px is 6e-4 px², the level of the
    # 16×16 sub-pixel sampling's own error (measured 0.07 px; 0.006 px with 24×24)
    assert fit.ok and fit.diameter_px < 0.1


@pytest.mark.parametrize("lam_n_px,lo,hi", [(1.0, 1.80, 1.90), (4.0, 1.50, 1.60)])
def test_disk_equivalent_of_a_pure_airy_pattern(lam_n_px, lo, hi):
    # the figure the module docstring quotes (measured 1.85 λN at λN = 1 px, 1.55 at 4 px)
    a, b, inside = edge()
    img = synthetic_edge(100, a, b, inside, 0.0, (lam_n_px,))
    plain = measure.fit_edge(img, a, b, inside)
    assert lo < plain.diameter_px / lam_n_px < hi


def test_airy_lsf_matches_direct_quadrature():
    lam = 2.5
    taps = measure.airy_lsf(lam, 30.0)
    x = (np.arange(len(taps)) - (len(taps) - 1) // 2) * measure.GRID_STEP_PX
    xs, e = airy_esf_reference(lam, x_max=100.0, dx=0.01)  # the taps' own grid
    esf_ref = np.interp(x, xs, e)
    esf = np.cumsum(taps) - 0.5 * taps  # at the taps' centres
    # cut at ±30 px and renormalised: the reference maps onto it affinely (a·E + b)
    A = np.stack([esf_ref, np.ones_like(esf_ref)], axis=1)
    coef, *_ = np.linalg.lstsq(A, esf, rcond=None)
    assert np.max(np.abs(A @ coef - esf)) < 3e-6
    assert coef[0] == pytest.approx(1.0, abs=0.02)
    assert np.argmax(taps) == (len(taps) - 1) // 2 and np.allclose(taps, taps[::-1], atol=1e-12)


def test_diffraction_rejects_a_non_positive_lambda_n():
    with pytest.raises(ValueError):
        measure.airy_lsf(0.0, 10.0)


@pytest.mark.parametrize("diameter,lam_n_px", [(0.0, 0.5), (0.0, 2.0), (4.0, 1.0), (6.0, 3.0)])
def test_disk_equivalent_of_the_model_is_what_the_plain_fit_reads(diameter, lam_n_px):
    # the study's model_total_px: the plain fit's reading predicted in 1-D from the model, vs the
    # plain fit of the independent synthetic edge (16×16 sub-pixel positions, 80 px long); measured
    # +0.24 % (in focus, λN = 0.5 px), −0.04 %, +0.02 %, −0.04 %
    a, b, inside = edge()
    img = synthetic_edge(100, a, b, inside, diameter / 2, (lam_n_px,))
    plain = measure.fit_edge(img, a, b, inside)
    dif = measure.Diffraction((lam_n_px * PITCH_M,), (PITCH_M, PITCH_M))
    predicted = measure.disk_equivalent_diameter_px(diameter / 2, plain.normal, dif, 80.0)
    assert predicted == pytest.approx(plain.diameter_px, rel=5e-3)
