"""Mitsuba's samplers: which one a render uses, and how many samples it really takes.

Mitsuba rounds some sample counts up (and says so in a log line): ``stratified`` to a square,
``multijitter`` to a·⌈n/a⌉ with a = ⌊√n⌋, ``orthogonal`` to the square of a prime, ``ldsampler``
to a power of 4 of at least 4. :func:`samples_taken` is that rule, checked against Mitsuba 3.9.1's
own ``sample_count()`` for every count from 1 to 299 and every kind
(``tests/core/test_sampler_choice.py``). lenssim's own choices (``auto``, the calibration
datasets' default) only take kinds that keep the count asked, so the samples taken are the
samples asked; a kind the scene names itself is used as named, and the truth records both
counts (``render.spp`` and ``render.samples_per_pixel_taken``).

Pure: nothing here imports Mitsuba.
"""

from __future__ import annotations

import math

KINDS = ("stratified", "independent", "multijitter", "orthogonal", "ldsampler")


def _is_prime(p: int) -> bool:
    return p > 1 and all(p % d for d in range(2, math.isqrt(p) + 1))


def samples_taken(kind: str, n: int) -> int:
    """The samples per pixel Mitsuba's sampler ``kind`` takes when asked for ``n`` ≥ 1."""
    n = int(n)
    if kind == "stratified":
        root = math.isqrt(n)
        return n if root * root == n else (root + 1) ** 2
    if kind == "multijitter":
        a = max(1, math.isqrt(n))
        return a * -(-n // a)
    if kind == "orthogonal":
        p = max(2, math.isqrt(n))
        while not (_is_prime(p) and p * p >= n):
            p += 1
        return p * p
    if kind == "ldsampler":
        m = 4
        while m < n:
            m *= 4
        return m
    if kind == "independent":
        return n
    raise ValueError(f"unknown sampler {kind!r} (known: {', '.join(KINDS)})")


def first_exact(preferred, n: int) -> str:
    """The first kind of ``preferred`` that takes exactly ``n`` samples; ``independent`` (which
    takes any count) when none does."""
    for kind in preferred:
        if samples_taken(kind, n) == n:
            return kind
    return "independent"


def resolve(kind: str, n: int) -> str:
    """The kind a render with ``render.sampler = kind`` and ``n`` samples per rendered pixel uses:
    ``auto`` is ``stratified`` (about half the corner error of ``independent`` on checkerboards,
    DESIGN.md) when it keeps ``n``, else ``independent``; any other kind as named."""
    return first_exact(("stratified",), n) if kind == "auto" else kind


def sampler_dict(kind: str, n: int) -> dict:
    """Mitsuba's ``load_dict`` entry of the sampler (``kind`` resolved by :func:`resolve`)."""
    return {"type": resolve(kind, n), "sample_count": int(n)}
