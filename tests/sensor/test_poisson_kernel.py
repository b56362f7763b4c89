"""The Dr.Jit Poisson kernel (:mod:`lenssim.sensor.poisson`) against scipy's pmf in float64, its
determinism, and its handling of zero, negative and non-finite means."""

from __future__ import annotations

import decimal
import types

import numpy as np
import pytest
from scipy import stats

from lenssim.sensor import noise, poisson

pytestmark = pytest.mark.skipif(poisson.backend() is None, reason="no Dr.Jit backend")

N_SAMPLES = 1_000_000
#: The χ² test fails for p below this (a correct sampler fails it once in 1000 seeds).
P_MIN = 1e-3
#: Bins of the χ² test hold at least this many expected counts (tails merged).
MIN_EXPECTED = 20.0


def _draw(lam: float, n: int = N_SAMPLES, seed: int = 11, frame_index: int = 0) -> np.ndarray:
    """n counts of mean λ from the kernel, as float64 (exact integers for λ ≤ 1e4)."""
    return noise.poisson_counts(np.full((n // 1000, 1000), lam, np.float32), seed, frame_index).astype(np.float64)


def chi2_pvalue(counts: np.ndarray, lam: float) -> float:
    """p-value of Pearson's χ² of the counts' histogram against Poisson(λ)'s pmf (float64): one
    bin per integer between the quantiles where the expected tail holds MIN_EXPECTED, plus the
    two tails."""
    n = counts.size
    lo = int(stats.poisson.ppf(MIN_EXPECTED / n, lam))
    hi = int(stats.poisson.isf(MIN_EXPECTED / n, lam))
    ks = np.arange(lo + 1, hi)
    expected = n * np.concatenate(
        [[stats.poisson.cdf(lo, lam)], stats.poisson.pmf(ks, lam), [stats.poisson.sf(hi - 1, lam)]]
    )
    observed = np.bincount((np.clip(counts.ravel(), lo, hi) - lo).astype(np.int64), minlength=hi - lo + 1).astype(
        np.float64
    )
    assert observed.sum() == n and expected.sum() == pytest.approx(n, rel=1e-9)
    chi2 = float(np.sum((observed - expected) ** 2 / expected))
    return float(stats.chi2.sf(chi2, expected.size - 1))


@pytest.mark.parametrize("lam", [0.1, 3.0, 9.99, 10.0, 30.0, 1e4])
def test_kernel_matches_the_poisson_pmf(lam):
    lam = float(np.float32(lam))
    k = _draw(lam)
    assert np.all(k == np.round(k)) and k.min() >= 0
    n = k.size
    assert abs(k.mean() - lam) < 5 * np.sqrt(lam / n)
    # sample variance of Poisson(λ) has variance (μ₄ − σ⁴)/n = (λ + 2λ²)/n
    assert abs(k.var() - lam) < 5 * np.sqrt((lam + 2 * lam * lam) / n)
    assert chi2_pvalue(k, lam) > P_MIN


def test_kernel_and_numpy_generator_agree_on_a_mixed_image():
    """Both samplers on the same image of means (0 to 2e4): the per-pixel standardised residuals
    have the same distribution (two-sample Kolmogorov–Smirnov)."""
    mean = np.random.default_rng(4).uniform(0, 2e4, (500, 1000)).astype(np.float32)
    mean[:100] = np.random.default_rng(5).uniform(0, 12, (100, 1000)).astype(np.float32)  # both samplers
    ours = noise.poisson_counts(mean, 3, 1).astype(np.float64)
    theirs = np.random.default_rng(6).poisson(mean.astype(np.float64))
    m = np.maximum(mean.astype(np.float64), 1e-9)
    ks = stats.ks_2samp(((ours - m) / np.sqrt(m)).ravel(), ((theirs - m) / np.sqrt(m)).ravel())
    assert ks.pvalue > P_MIN


def _log_pmf_decimal(k: float, lam: float) -> float:
    """log P(k; λ) in 60-digit decimals, Stirling's series to x⁻⁵ (exact to float64 for k ≥ 1e6)."""
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        x, lam_d = decimal.Decimal(k) + 1, decimal.Decimal(lam)
        pi = decimal.Decimal("3.14159265358979323846264338327950288419716939937510582097494")
        log_gamma = (
            (x - decimal.Decimal(0.5)) * x.ln()
            - x
            + (2 * pi).ln() / 2
            + 1 / (12 * x)
            - 1 / (360 * x**3)
            + 1 / (1260 * x**5)
        )
        return float(decimal.Decimal(k) * lam_d.ln() - lam_d - log_gamma)


def test_log_pmf_matches_scipy_and_stays_exact_at_huge_means():
    """The acceptance test's log P(k; λ) (numpy as the array module) against scipy in float64 where
    scipy is accurate (λ ≤ 1e6), and against 60-digit decimals far above, where the textbook
    k·log λ − λ − log k! in float64 loses ε·λ·log λ (≈ 8 at λ = 1e15)."""
    np_dr = types.SimpleNamespace(log=np.log, abs=np.abs, select=np.where)
    with np.errstate(invalid="ignore", divide="ignore"):
        for lam in (10.0, 37.5, 1e3, 1e6):
            k = np.unique(np.round(lam + np.sqrt(lam) * np.linspace(-8, 8, 161)).clip(0))
            ours = poisson.log_pmf(np_dr, k, k + 1 - lam, lam, np.log(lam), 1 / lam)
            np.testing.assert_allclose(ours, stats.poisson.logpmf(k, lam), rtol=0, atol=1e-9 * max(1.0, np.log(lam)))
        for lam in (1e15 + 0.25, 2.0**100):
            base = np.floor(lam)
            k = base + np.array([-(2.0**40), -3e7, 0.0, 1.0, 3e7, 2.0**40])
            ours = poisson.log_pmf(np_dr, k, (k - base) + 1 - (lam - base), lam, np.log(lam), 1 / lam)
            exact = [_log_pmf_decimal(float(v), lam) for v in k]
            np.testing.assert_allclose(ours, exact, rtol=1e-12, atol=1e-9)


def test_counts_are_deterministic_for_seed_and_frame_and_do_not_depend_on_chunks_or_shape(monkeypatch):
    mean = np.random.default_rng(2).uniform(0, 60, (300, 700)).astype(np.float32)
    first = noise.poisson_counts(mean, 7, 2)
    assert np.array_equal(first, noise.poisson_counts(mean, 7, 2))
    assert np.array_equal(first.ravel(), noise.poisson_counts(mean.ravel(), 7, 2))
    in_place = mean.copy()
    noise.poisson_counts(in_place, 7, 2, out=in_place)
    assert np.array_equal(first, in_place)
    monkeypatch.setattr(poisson, "CHUNK_ELEMENTS", 3 * 700)  # several launches of 3 rows
    assert np.array_equal(first, noise.poisson_counts(mean, 7, 2))
    assert np.mean(first != noise.poisson_counts(mean, 7, 3)) > 0.9  # another frame
    assert np.mean(first != noise.poisson_counts(mean, 8, 2)) > 0.9  # another seed


def test_zero_negative_and_non_finite_means():
    mean = np.array([[0.0, -0.0, -3.0, -np.inf, 1e-30, 5.0]], np.float32)
    k = noise.poisson_counts(mean, 1, 0)
    assert np.array_equal(k[0, :5], np.zeros(5, np.float32))
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="finite"):
            noise.poisson_counts(np.array([[1.0, bad]], np.float32), 1, 0)
    assert noise.poisson_counts(np.zeros((0, 4), np.float32), 1, 0).shape == (0, 4)


def test_huge_means_give_the_mean_to_float32_rounding():
    lam = np.float32(1e30)
    k = noise.poisson_counts(np.full((10, 100), lam, np.float32), 1, 0).astype(np.float64)
    # std 1e15 is far under float32's spacing at 1e30 (~7e22): every count rounds to λ's neighbours
    assert np.all(np.abs(k - np.float64(lam)) <= np.spacing(lam))


def test_without_dr_jit_numpy_draws_the_same_distribution(monkeypatch):
    monkeypatch.setattr(poisson, "backend", lambda: None)
    k = _draw(30.0, 200_000)
    assert np.array_equal(
        k, noise.poisson_counts_numpy(np.full((200, 1000), 30.0, np.float32), 11, 0, np.empty((200, 1000), np.float32))
    )
    assert chi2_pvalue(k, 30.0) > P_MIN
