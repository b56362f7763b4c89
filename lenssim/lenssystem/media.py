"""Refractive index of the media a prescription names: air, catalog glasses, model glasses.

Each dispersion formula is written once, as arithmetic plus calls through an array namespace
``xp`` (:mod:`lenssim.lens.xp`), so that the same code gives the float64 reference and runs
inside the Dr.Jit ray kernel. Wavelengths in nm.

Formulas:

``cauchy``  n(λ) = A + B/λ², the two-term fit through n_d and V_d of
            :func:`lenssim.lens.chromatic.cauchy_coefficients` (coefficients (A, B) with B in m²);
            a model glass ``{ n_d, V_d }``. V_d = inf gives a constant index.
``sellmeier3``  n² = 1 + Σᵢ Bᵢ·λ²/(λ² − Cᵢ), i = 1..3, λ in µm; coefficients (B1, B2, B3, C1, C2,
            C3), C in µm². The Schott and Ohara catalogs (Schott, *Optical Glass — Data Sheets*,
            "Dispersion formula"; opticalglass's ``schott.py``, ``ohara.py``).
``laurent``  n² = A0 + A1·λ² + A2·λ⁻² + A3·λ⁻⁴ + A4·λ⁻⁶ + A5·λ⁻⁸, λ in µm; coefficients (A0 … A5).
            Schott's former formula, which the Hoya and CDGM catalogs use (opticalglass's
            ``hoya.py``, ``cdgm.py``).

Catalog formulas take the wavelength in air and give the index relative to air, as the catalogs
state them. Only ``+ − × ÷`` and ``xp.sqrt`` are used, so a Dr.Jit kernel can evaluate them.

Media come from a prescription's text through :func:`medium_from_spec`: ``"air"``, a glass name
(:func:`lenssim.lenssystem.catalog.glass`), ``{ glass, catalog }`` or ``{ n_d, V_d }``.
"""

from __future__ import annotations

import math

from lenssim.errors import ConfigError, RangeError, TypeMismatchError, UnknownKeyError
from lenssim.lens.xp import NP
from lenssim.lenssystem.catalog import glass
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


_MODEL_KEYS = ("n_d", "V_d")
_GLASS_KEYS = ("glass", "catalog")


def medium_from_spec(spec, source: str | None = None, key: str | None = None) -> Medium:
    """The medium a prescription file names at ``key`` of ``source`` (for messages):

    - ``"air"`` (any case);
    - a glass name, e.g. ``"N-BK7"`` (:func:`lenssim.lenssystem.catalog.glass`);
    - ``{ glass = "N-BK7", catalog = "Schott" }`` (catalog optional);
    - ``{ n_d = 1.5168, V_d = 64.17 }``: a model glass (1 ≤ n_d ≤ 4; V_d > 0, ``inf`` for none).

    Raises :class:`lenssim.errors.ConfigError` (one line naming ``source`` and ``key``)."""
    if isinstance(spec, str):
        if spec.strip().lower() == "air":
            return AIR
        return _catalog_glass(spec, None, source, key)
    if not isinstance(spec, dict):
        raise TypeMismatchError(source, key, f"must be \"air\", a glass name, {{ glass, catalog }} or {{ n_d, V_d }} "
                                             f"(got {type(spec).__name__})")
    keys = set(spec)
    if keys & set(_GLASS_KEYS) or not keys & set(_MODEL_KEYS):
        allowed = _GLASS_KEYS
    else:
        allowed = _MODEL_KEYS
    for k in spec:
        if k not in allowed:
            import difflib

            near = difflib.get_close_matches(str(k), _GLASS_KEYS + _MODEL_KEYS, n=1)
            hint = f'did you mean "{near[0]}"? ' if near else ""
            raise UnknownKeyError(source, f"{key}.{k}" if key else str(k),
                                  f"unknown key ({hint}a medium table holds glass and catalog, or n_d and V_d)",
                                  valid=allowed)
    if allowed == _GLASS_KEYS:
        name, catalog = spec.get("glass"), spec.get("catalog")
        if not isinstance(name, str):
            raise TypeMismatchError(source, f"{key}.glass" if key else "glass", "must be a glass name (a string)")
        if catalog is not None and not isinstance(catalog, str):
            raise TypeMismatchError(source, f"{key}.catalog" if key else "catalog",
                                    "must be a catalog name (Schott, Ohara, Hoya, CDGM)")
        return _catalog_glass(name, catalog, source, key)
    values = {}
    for k in _MODEL_KEYS:
        v = spec.get(k)
        where = f"{key}.{k}" if key else k
        if v is None:
            raise TypeMismatchError(source, where, "missing: a model glass needs n_d and V_d (V_d = inf: no dispersion)")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeMismatchError(source, where, f"must be a number (got {v!r})")
        values[k] = float(v)
    n_d, V_d = values["n_d"], values["V_d"]
    if not (1.0 <= n_d <= 4.0):
        raise RangeError(source, f"{key}.n_d" if key else "n_d", f"must be 1 ≤ n_d ≤ 4 (got {n_d:g})")
    if not (V_d > 0):
        raise RangeError(source, f"{key}.V_d" if key else "V_d", f"must be > 0, or inf for no dispersion (got {V_d:g})")
    return model_glass(n_d, V_d)


def _catalog_glass(name: str, catalog: str | None, source, key) -> Medium:
    try:
        return glass(name, catalog)
    except ConfigError as exc:
        raise exc.relocated(source, key) from None


__all__ = ["AIR", "glass", "medium_from_spec", "model_glass", "refractive_index"]
