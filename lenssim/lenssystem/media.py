"""The media a prescription names: air, catalog glasses, model glasses.

Media come from a prescription's text through :func:`medium_from_spec`: ``"air"``, a glass name
(:func:`lenssim.lenssystem.catalog.glass`), ``{ glass, catalog }`` or ``{ n_d, V_d }``. A model
glass (:func:`model_glass`) is dispersed by the two-term Cauchy fit through its n_d and V_d; the
dispersion formulas and their index, the same code for numpy and Dr.Jit, are
:mod:`lenssim.lenssystem.dispersion`'s. Wavelengths in nm.
"""

from __future__ import annotations

import math

from lenssim.base.errors import ConfigError, RangeError, TypeMismatchError, UnknownKeyError
from lenssim.lens.chromatic import cauchy_coefficients
from lenssim.lenssystem.catalog import glass
from lenssim.lenssystem.prescription import AIR, Medium

#: The smallest Abbe number a model glass may have: optical materials lie above about 10 (rutile,
#: 9.8); far below, the Cauchy fit's B (∝ 1/V_d) leaves float64 (a V_d of 1e-313 overflowed).
MIN_ABBE = 1.0


def model_glass(n_d: float, V_d: float = math.inf) -> Medium:
    """A model glass of index ``n_d`` (at 587.56 nm, ≥ 1) and Abbe number ``V_d`` (> 0; inf = no
    dispersion), dispersed by the two-term Cauchy fit."""

    if math.isinf(V_d):
        coefficients = (float(n_d), 0.0)
    else:
        A, B = cauchy_coefficients(float(n_d), float(V_d))
        coefficients = (float(A), float(B))
    name = f"model n_d={n_d:g} V_d={V_d:g}"
    return Medium("model", name=name, formula="cauchy", coefficients=coefficients, n_d=float(n_d), V_d=float(V_d))


_MODEL_KEYS = ("n_d", "V_d")
_GLASS_KEYS = ("glass", "catalog")


def medium_from_spec(spec, source: str | None = None, key: str | None = None) -> Medium:
    """The medium a prescription file names at ``key`` of ``source`` (for messages):

    - ``"air"`` (any case);
    - a glass name, e.g. ``"N-BK7"`` (:func:`lenssim.lenssystem.catalog.glass`);
    - ``{ glass = "N-BK7", catalog = "Schott" }`` (catalog optional);
    - ``{ n_d = 1.5168, V_d = 64.17 }``: a model glass (1 ≤ n_d ≤ 4; V_d > 0, ``inf`` for none).

    Raises :class:`lenssim.base.errors.ConfigError` (one line naming ``source`` and ``key``)."""
    if isinstance(spec, str):
        if spec.strip().lower() == "air":
            return AIR
        return _catalog_glass(spec, None, source, key)
    if not isinstance(spec, dict):
        raise TypeMismatchError(
            source,
            key,
            f'must be "air", a glass name, {{ glass, catalog }} or {{ n_d, V_d }} (got {type(spec).__name__})',
        )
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
            raise UnknownKeyError(
                source,
                f"{key}.{k}" if key else str(k),
                f"unknown key ({hint}a medium table holds glass and catalog, or n_d and V_d)",
                valid=allowed,
            )
    if allowed == _GLASS_KEYS:
        name, catalog = spec.get("glass"), spec.get("catalog")
        if not isinstance(name, str):
            raise TypeMismatchError(source, f"{key}.glass" if key else "glass", "must be a glass name (a string)")
        if catalog is not None and not isinstance(catalog, str):
            raise TypeMismatchError(
                source, f"{key}.catalog" if key else "catalog", "must be a catalog name (Schott, Ohara, Hoya, CDGM)"
            )
        return _catalog_glass(name, catalog, source, key)
    values = {}
    for k in _MODEL_KEYS:
        v = spec.get(k)
        where = f"{key}.{k}" if key else k
        if v is None:
            raise TypeMismatchError(
                source, where, "missing: a model glass needs n_d and V_d (V_d = inf: no dispersion)"
            )
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeMismatchError(source, where, f"must be a number (got {v!r})")
        values[k] = float(v)
    n_d, V_d = values["n_d"], values["V_d"]
    if not (1.0 <= n_d <= 4.0):
        raise RangeError(source, f"{key}.n_d" if key else "n_d", f"must be 1 ≤ n_d ≤ 4 (got {n_d:g})")
    if not (V_d >= MIN_ABBE):
        raise RangeError(
            source, f"{key}.V_d" if key else "V_d", f"must be >= {MIN_ABBE:g}, or inf for no dispersion (got {V_d:g})"
        )
    return model_glass(n_d, V_d)


def _catalog_glass(name: str, catalog: str | None, source, key) -> Medium:
    try:
        return glass(name, catalog)
    except ConfigError as exc:
        raise exc.relocated(source, key) from None


__all__ = ["AIR", "glass", "medium_from_spec", "model_glass"]
