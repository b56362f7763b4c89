"""Exact Poisson counts in one Dr.Jit kernel: inversion below λ = 10, Hörmann's PTRS above, float64.

Each element (lane) of the flattened (C-order) array of means draws from its own PCG32 stream, seeded
from (key, element index) alone, so the counts do not depend on the thread count, the SIMD width, the
chunk size or the backend's scheduling. The key is a 128-bit hash of (render seed, frame index, stream)
made by :class:`numpy.random.SeedSequence`.

Per lane, with λ = max(mean, 0) in float64 (a float32 mean converts exactly):

* λ < 10: inversion by sequential search (Devroye 1986, *Non-Uniform Random Variate Generation*,
  §X.3.2): one uniform U; k = 0, p = F = e^−λ; while U > F: k += 1, p ·= λ/k, F += p (stopping
  too once p no longer changes F in float64, where the tail left weighs < 1e-16). λ = 0 gives 0.
* λ ≥ 10: W. Hörmann, "The transformed rejection method for generating Poisson random variables",
  *Insurance: Mathematics and Economics* 12 (1993) 39–45, algorithm PTRS with the paper's constants
  b = 0.931 + 2.53·√λ, a = −0.059 + 0.02483·b, α = 1.1239 + 1.1328/(b − 3.4),
  v_r = 0.9277 − 3.6224/(b − 2) (numpy's ``random_poisson_ptrs`` uses the same). The acceptance test
  ``log V + log(1/α) − log(a/u_s² + b) ≤ k·log λ − λ − log k!`` is evaluated without the
  cancellation of its O(λ log λ) terms (which makes the textbook form inexact above λ ≈ 1e13 in
  float64, and is why numpy refuses λ above ~9.2e18): with x = k + 1 = λ(1 + t) ≥ 7 and Stirling's
  series for log Γ(x) (the Bernoulli terms B₂ₙ/(2n(2n−1)), n = 1…10, as numpy's ``random_loggam``),
  ``k·log λ − λ − log Γ(x) = −λ·g(t) + ½·log1p(t) − ½·log λ − ½·log 2π − S(x)``,
  g(t) = (1 + t)·log1p(t) − t (its Taylor series for |t| < 0.01), S(x) the series' 1/x terms;
  k ≤ 5 uses log k! directly. The proposal's integer part is kept apart from λ's, so k − λ is exact
  for every λ up to float32's largest value.

Uniforms have 53 random bits (two PCG32 outputs), as numpy's. The count is returned as float32,
rounded once from the exact integer for λ < 2^53 (above, k is first rounded to float64: a
relative difference below 1.2e-16, far under float32's spacing).

References: Hörmann (1993) above; M. E. O'Neill, "PCG: a family of simple fast space-efficient
statistically good algorithms for random number generation", HMC-CS-2014-0905 (2014); the seeding
mix is splitmix64's finaliser (Steele, Lea, Flood, "Fast splittable pseudorandom number generators",
OOPSLA 2014).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from lenssim.base import llvm

#: Below this mean the kernel inverts the CDF; from it on, PTRS (numpy's switch point too).
PTRS_MIN_MEAN = 10.0
#: Elements per kernel launch: bounds the Dr.Jit buffers (8 bytes an element) without changing the counts.
CHUNK_ELEMENTS = 1 << 22
#: Inversion stops where the next probability no longer changes the float64 CDF (p < F·2⁻⁵⁴):
#: the tail left out weighs below 1e-16, and a uniform above the rounded CDF's limit gets that k.
_INVERSION_STALL = 2.0**-54
_GOLDEN = 0x9E3779B97F4A7C15
# Stirling's series for log Γ, B₂ₙ/(2n(2n−1)): 1/12, −1/360, 1/1260, … (n = 1…10)
_STIRLING = (
    8.333333333333333e-02,
    -2.777777777777778e-03,
    7.936507936507937e-04,
    -5.952380952380952e-04,
    8.417508417508418e-04,
    -1.917526917526918e-03,
    6.410256410256410e-03,
    -2.955065359477124e-02,
    1.796443723688307e-01,
    -1.39243221690590e00,
)
_HALF_LOG_2PI = 0.5 * 1.8378770664093453
_LOG_FACTORIAL = tuple(math.lgamma(k + 1.0) for k in range(6))


def backend() -> str | None:
    """The Dr.Jit backend the kernel runs on: the active Mitsuba variant's (``"cuda"`` for a
    ``cuda_*`` variant), else ``"llvm"`` where Dr.Jit's LLVM backend works, else None (no Dr.Jit
    backend: the caller uses numpy). Without a Mitsuba variant (``lenssim sensor ptc``) lenssim's
    libLLVM choice (:func:`lenssim.base.llvm.configure_llvm`) is applied before Dr.Jit is imported."""
    mi = sys.modules.get("mitsuba")
    variant = None
    if mi is not None:
        try:
            variant = mi.variant()
        except Exception:  # noqa: BLE001 - no variant set
            variant = None
    try:
        if "drjit" not in sys.modules:
            llvm.configure_llvm()
        import drjit as dr

        if variant and variant.startswith("cuda") and dr.has_backend(dr.JitBackend.CUDA):
            return "cuda"
        return "llvm" if dr.has_backend(dr.JitBackend.LLVM) else None
    except Exception:  # noqa: BLE001 - Dr.Jit missing or its backend failed to initialise
        return None


def stream_key(seed: int, frame_index: int, tag: int, stream: int) -> tuple[int, int]:
    """Two 64-bit words that key one frame's stream: the PCG32 state and sequence of element i are
    splitmix64(word + i·φ) of each (φ = 0x9E3779B97F4A7C15)."""
    words = np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFF, int(frame_index), tag, stream, 0x504F]).generate_state(
        2, np.uint64
    )
    return int(words[0]), int(words[1])


def _mix64(z):
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9
    z = (z ^ (z >> 27)) * 0x94D049BB133111EB
    return z ^ (z >> 31)


def _log1p(dr, t):
    """log(1 + t) to a few ulp (Goldberg's correction of log(u) for the rounding of u = 1 + t)."""
    u = 1.0 + t
    return dr.select(u == 1.0, t, dr.log(u) * (t / (u - 1.0)))


def _stream(mod, dr, key, index):
    """The PCG32 generator of elements ``index`` (UInt64) of the stream ``key``."""
    rng = mod.PCG32(1)
    rng.seed(_mix64(key[0] + index * _GOLDEN), _mix64(key[1] + index * _GOLDEN))
    return rng


def _uniform(mod, rng):
    """[0, 1) with 53 random bits (two PCG32 outputs), as numpy's doubles."""
    return mod.Float64(rng.next_uint64() >> 11) * (2.0**-53)


def _inversion(mod, dr, rng, lam):
    """Poisson(λ) for λ < 10 by sequential search: one uniform, k + 1 steps (float64 count). The
    search also stops once the terms are too small to change the float64 CDF (at k ≈ 45 for λ
    near 10), so the rounding of F never sends a uniform near 1 to a huge count."""
    u = _uniform(mod, rng)
    p = dr.exp(-lam)

    def step(k, p, f):
        k = k + 1.0
        p = p * (lam / k)
        return k, p, f + p

    k, _, _ = dr.while_loop(
        (dr.zeros(mod.Float64, dr.width(lam)), p, mod.Float64(p)),
        lambda k, p, f: (u > f) & (p > f * _INVERSION_STALL),
        step,
    )
    return k


def log_pmf(dr, k, d, lam, log_lam, inv_lam):
    """log P(k; λ) = k·log λ − λ − log k! for whole numbers k ≥ 0 and λ ≥ 10 (any array module
    ``dr`` with log, abs, select: Dr.Jit or a numpy namespace), given d = k + 1 − λ (exact),
    log λ and 1/λ. For k ≥ 6 the form of the module docstring, whose error stays at a few ulp of
    its largest term for every λ up to 3.4e38 (the textbook form loses ε·λ·log λ)."""
    x = k + 1.0
    t = d * inv_lam  # (x − λ)/λ
    lp = _log1p(dr, t)
    series = 0.0  # g(t) = (1 + t)·log1p(t) − t = Σ_{n≥2} (−t)^n / (n(n−1)) for |t| < 0.01
    for n in range(11, 1, -1):
        series = series * t + (1.0 if n % 2 == 0 else -1.0) / (n * (n - 1))
    g = dr.select(dr.abs(t) < 0.01, series * t * t, (1.0 + t) * lp - t)
    inv_x = 1.0 / x
    inv_x2 = inv_x * inv_x
    s = _STIRLING[9]
    for c in reversed(_STIRLING[:9]):
        s = s * inv_x2 + c
    big = -lam * g + 0.5 * lp - 0.5 * log_lam - _HALF_LOG_2PI - s * inv_x
    log_fact = dr.select(
        k < 3.0,
        dr.select(k < 2.0, 0.0, _LOG_FACTORIAL[2]),
        dr.select(k < 4.0, _LOG_FACTORIAL[3], dr.select(k < 5.0, _LOG_FACTORIAL[4], _LOG_FACTORIAL[5])),
    )
    return dr.select(k >= 6.0, big, k * log_lam - lam - log_fact)


class _PTRS:
    """Hörmann's PTRS for one λ ≥ 10 per lane: the constants (numpy's), a proposal with its quick
    acceptance, and the full acceptance test."""

    def __init__(self, mod, dr, lam):
        self.mod, self.dr, self.lam = mod, dr, lam
        self.b = 0.931 + 2.53 * dr.sqrt(lam)
        self.a = -0.059 + 0.02483 * self.b
        self.vr = 0.9277 - 3.6224 / (self.b - 2.0)
        self.lam_int = dr.floor(lam)
        self.lam_frac = lam - self.lam_int

    def propose(self, rng):
        """(k, k − ⌊λ⌋, quick, refuse, u_s, V) of k = ⌊(2a/u_s + b)·U + λ + 0.43⌋, ⌊λ⌋ kept apart
        so that k − λ is exact for every λ."""
        dr = self.dr
        uu = _uniform(self.mod, rng) - 0.5
        v = _uniform(self.mod, rng)
        us = 0.5 - dr.abs(uu)
        off = dr.floor((2.0 * self.a / us + self.b) * uu + self.lam_frac + 0.43)
        quick = (us >= 0.07) & (v <= self.vr)
        refuse = (off < -self.lam_int) | ((us < 0.013) & (v > us))
        return self.lam_int + off, off, quick, refuse, us, v

    def sampler(self):
        """A function (rng) -> float64 count: proposals until one is accepted. The loop-invariant
        logarithms are taken once, here."""
        dr, mod, lam = self.dr, self.mod, self.lam
        log_lam = dr.log(lam)
        inv_lam = 1.0 / lam
        inv_alpha = 1.1239 + 1.1328 / (self.b - 3.4)

        def body(rng, k, done):
            kk, off, quick, refuse, us, v = self.propose(rng)
            us2 = us * us
            # log V + log(1/α) − log(a/u_s² + b) as one logarithm ≤ log P(k; λ)
            test = dr.log(v * inv_alpha * us2 / (self.a + self.b * us2)) <= log_pmf(
                dr, kk, off + 1.0 - self.lam_frac, lam, log_lam, inv_lam
            )
            ok = quick | (~refuse & test)
            return rng, dr.select(ok, kk, k), ok

        def sample(rng):
            n = dr.width(lam)
            _, k, _ = dr.while_loop(
                (rng, dr.zeros(mod.Float64, n), dr.zeros(mod.Bool, n)), lambda rng, k, done: ~done, body
            )
            return k

        return sample


def _first_pass(mod, dr, mean, key, offset, stats):
    """Kernel 1, every element: the count where λ < 10 (inversion) or where PTRS's first proposal
    passes its quick test (no logarithm), and the mask of the others, left for :func:`_second_pass`.
    ``stats[1]`` counts the means that are NaN or +inf (their count is left 0)."""
    n = dr.width(mean)
    rng = _stream(mod, dr, key, dr.arange(mod.UInt64, n) + offset)
    raw = mod.Float64(mean)
    lam = dr.select((raw > 0.0) & (raw < math.inf), raw, 0.0)  # negative means (−0, −inf) are 0
    small = lam < PTRS_MIN_MEAN

    def invert(rng, lam):
        return _inversion(mod, dr, rng, lam), dr.zeros(mod.Bool, n)

    def quick(rng, lam):
        k, _, ok, _, _, _ = _PTRS(mod, dr, lam).propose(rng)
        return dr.select(ok, k, 0.0), ~ok

    k, left = dr.if_stmt((rng, lam), small, invert, quick)
    dr.scatter_add(stats, mod.UInt32(1), mod.UInt32(1), ~(raw < math.inf))
    return mod.Float(k), left


def _pack(mod, dr, left, stats):
    """The indices of the elements ``left`` (in no particular order), their number in ``stats[0]``."""
    n = dr.width(left)
    index = dr.empty(mod.UInt32, n)
    slot = dr.scatter_inc(stats, mod.UInt32(0), left)
    dr.scatter(index, dr.arange(mod.UInt32, n), slot, left)
    return index


def _second_pass(mod, dr, mean, key, offset, left_index, count):
    """Kernel 2, the ``count`` elements listed in ``left_index``: PTRS from the start of their
    streams (the same proposals the first pass saw), each count depending on its element only."""
    index = dr.gather(mod.UInt32, left_index, dr.arange(mod.UInt32, count))
    lam = mod.Float64(dr.gather(mod.Float, mean, index))
    rng = _stream(mod, dr, key, mod.UInt64(index) + offset)
    return index, mod.Float(_PTRS(mod, dr, lam).sampler()(rng))


def _counts(mod, dr, mean, key, offset):
    """Float32 counts of the float32 means ``mean`` (elements offset, offset + 1, … of the stream),
    and the number of means that are NaN or +inf. The same numbers as one PTRS loop over every
    element, in two passes so that PTRS's full test (two logarithms) runs only on the elements whose
    first proposal needs it (20-45 %), packed together."""
    stats = dr.zeros(mod.UInt32, 2)
    counts, left = _first_pass(mod, dr, mean, key, offset, stats)
    dr.eval(counts, left, stats)
    left_index = _pack(mod, dr, left, stats)
    dr.eval(left_index, stats)
    n_left, bad = (int(v) for v in stats.numpy())
    if n_left:
        index, k = _second_pass(mod, dr, mean, key, offset, left_index, n_left)
        dr.scatter(counts, k, index)
    return counts, bad


def poisson_counts_dr(mean_e: np.ndarray, key: tuple[int, int], out: np.ndarray, backend_name: str) -> np.ndarray:
    """Fill ``out`` (float32, ``mean_e``'s shape; it may be ``mean_e``) with Poisson counts of
    ``mean_e`` (e⁻; negatives taken as 0) on Dr.Jit (``backend_name``: ``"llvm"`` or ``"cuda"``),
    :data:`CHUNK_ELEMENTS` elements (whole rows) per launch; element i of the flattened array draws
    from stream ``key``'s element i. Raises ValueError, before writing the chunk, if a mean is NaN
    or +inf."""
    import drjit as dr

    mod = dr.cuda if backend_name == "cuda" else dr.llvm
    key_dr = (dr.opaque(mod.UInt64, key[0]), dr.opaque(mod.UInt64, key[1]))
    flat = mean_e.reshape(1, -1) if mean_e.ndim < 2 else mean_e
    rows, row_size = flat.shape[0], int(np.prod(flat.shape[1:]))
    dest = out.reshape(flat.shape) if mean_e.ndim < 2 else out
    step = max(1, CHUNK_ELEMENTS // max(row_size, 1))
    for r0 in range(0, rows, step):
        block = np.ascontiguousarray(flat[r0 : r0 + step], dtype=np.float32)
        if not block.size:
            continue
        counts, bad = _counts(mod, dr, mod.Float(block.reshape(-1)), key_dr, dr.opaque(mod.UInt64, r0 * row_size))
        if bad:
            raise ValueError(f"Poisson means must be finite: {bad} are NaN or +inf")
        dest[r0 : r0 + step] = counts.numpy().reshape(block.shape)
    return out
