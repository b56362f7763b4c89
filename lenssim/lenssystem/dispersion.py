"""Dispersion formulas: the refractive index of a medium at a wavelength.

Each formula is written once, as arithmetic plus calls through an array namespace ``xp``
(:mod:`lenssim.lens.xp`), so that the same code gives the float64 reference and runs inside the
Dr.Jit ray kernel. Wavelengths in nm. A medium (:class:`lenssim.lenssystem.prescription.Medium`)
names its formula and coefficients; :meth:`Medium.index` evaluates them here.

Formulas:

``cauchy``  n(λ) = A + B/λ², the two-term fit through n_d and V_d of
            :func:`lenssim.lens.chromatic.cauchy_coefficients` (coefficients (A, B) with B in m²);
            a model glass ``{ n_d, V_d }`` (:func:`lenssim.lenssystem.media.model_glass`).
            V_d = inf gives a constant index.
``sellmeier3``  n² = 1 + Σᵢ Bᵢ·λ²/(λ² − Cᵢ), i = 1..3, λ in µm; coefficients (B1, B2, B3, C1, C2,
            C3), C in µm². The Schott and Ohara catalogs (Schott, *Optical Glass — Data Sheets*,
            "Dispersion formula"; opticalglass's ``schott.py``, ``ohara.py``).
``laurent``  n² = A0 + A1·λ² + A2·λ⁻² + A3·λ⁻⁴ + A4·λ⁻⁶ + A5·λ⁻⁸, λ in µm; coefficients (A0 … A5).
            Schott's former formula, which the Hoya and CDGM catalogs use (opticalglass's
            ``hoya.py``, ``cdgm.py``).

Catalog formulas take the wavelength in air and give the index relative to air, as the catalogs
state them. Only ``+ − × ÷`` and ``xp.sqrt`` are used, so a Dr.Jit kernel can evaluate them.
"""

from __future__ import annotations

from lenssim.lens.xp import NP


def refractive_index(medium, wavelength_nm, xp=None):
    """n of ``medium`` (a :class:`lenssim.lenssystem.prescription.Medium`) at ``wavelength_nm``
    (nm; array or Dr.Jit value), relative to air."""
    if xp is None or xp is NP:
        import numpy as np

        xp, wavelength_nm = NP, np.asarray(wavelength_nm, np.float64)
    if medium.kind == "air":
        return 1.0 + 0.0 * wavelength_nm
    if medium.formula == "cauchy":
        A, B = medium.coefficients
        lam_m = wavelength_nm * 1e-9
        return A + B / (lam_m * lam_m)
    if medium.formula == "sellmeier3":
        B1, B2, B3, C1, C2, C3 = medium.coefficients
        lam2 = (wavelength_nm * 1e-3) * (wavelength_nm * 1e-3)  # µm²
        return xp.sqrt(1.0 + B1 * lam2 / (lam2 - C1) + B2 * lam2 / (lam2 - C2) + B3 * lam2 / (lam2 - C3))
    if medium.formula == "laurent":
        A0, A1, A2, A3, A4, A5 = medium.coefficients
        lam2 = (wavelength_nm * 1e-3) * (wavelength_nm * 1e-3)  # µm²
        inv2 = 1.0 / lam2
        return xp.sqrt(A0 + A1 * lam2 + inv2 * (A2 + inv2 * (A3 + inv2 * (A4 + inv2 * A5))))
    raise ValueError(f"unknown dispersion formula {medium.formula!r} of {medium.name}")


__all__ = ["refractive_index"]
