"""Refractive index of the media a prescription names: air, catalog glasses, model glasses.

Each dispersion formula is written once, as arithmetic plus calls through an array namespace
``xp`` (:mod:`lenssim.lens.xp`), so that the same code gives the float64 reference and runs
inside the Dr.Jit ray kernel. Wavelengths in nm.

Formulas:

``cauchy``  n(λ) = A + B/λ², the two-term fit through n_d and V_d of
            :func:`lenssim.lens.chromatic.cauchy_coefficients` (coefficients (A, B) with B in m²);
            a model glass ``{ n_d, V_d }``. V_d = inf gives a constant index.
"""

from __future__ import annotations

import math

from lenssim.lens.xp import NP
from lenssim.lenssystem.prescription import AIR, Medium


def model_glass(n_d: float, V_d: float = math.inf) -> Medium:
    """A model glass of index ``n_d`` (at 587.56 nm, ≥ 1) and Abbe number ``V_d`` (> 0; inf = no
    dispersion), dispersed by the two-term Cauchy fit."""
    from lenssim.lens.chromatic import cauchy_coefficients

    if math.isinf(V_d):
        coefficients = (float(n_d), 0.0)
    else:
        A, B = cauchy_coefficients(float(n_d), float(V_d))
        coefficients = (float(A), float(B))
    name = f"model n_d={n_d:g} V_d={V_d:g}"
    return Medium("model", name=name, formula="cauchy", coefficients=coefficients, n_d=float(n_d), V_d=float(V_d))


def refractive_index(medium: Medium, wavelength_nm, xp=None):
    """n of ``medium`` at ``wavelength_nm`` (nm; array or Dr.Jit value), relative to air."""
    if xp is None or xp is NP:
        import numpy as np

        xp, wavelength_nm = NP, np.asarray(wavelength_nm, np.float64)
    if medium.kind == "air":
        return 1.0 + 0.0 * wavelength_nm
    if medium.formula == "cauchy":
        A, B = medium.coefficients
        lam_m = wavelength_nm * 1e-9
        return A + B / (lam_m * lam_m)
    raise ValueError(f"unknown dispersion formula {medium.formula!r} of {medium.name}")


__all__ = ["AIR", "model_glass", "refractive_index"]
