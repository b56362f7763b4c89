"""Media: the glass table against opticalglass's own catalogs, one formula for numpy and Dr.Jit,
the model glass against its definition, and the look-up's messages."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest

from lenssim.base.errors import ConfigError
from lenssim.lenssystem import catalog, dispersion, media

WAVELENGTHS_NM = np.array([400.0, 486.1327, 587.5618, 656.2725, 750.0])
LENSES = Path(__file__).resolve().parents[2] / "lenses"


def _reference_glass(medium):
    """opticalglass's own glass object for a row of our table (names: blanks removed)."""
    og = pytest.importorskip("opticalglass")
    import importlib

    module = importlib.import_module(f"opticalglass.{medium.catalog.lower()}")
    cls = {"Schott": "Schott", "Ohara": "Ohara", "Hoya": "Hoya", "CDGM": "CDGM"}[medium.catalog]
    cat = getattr(module, f"{cls}Catalog")()
    source = [n for n in cat.get_glass_names() if "".join(str(n).split()) == medium.name]
    assert len(source) == 1, (medium, source)
    assert og is not None
    return getattr(module, f"{cls}Glass")(source[0])


def _shipped_glasses():
    """Every catalog glass the shipped lenses name, plus one of each catalog."""
    from lenssim.lenssystem.readers import load_lens

    names = {
        ("N-BK7", "Schott"),
        ("N-SF5", "Schott"),
        ("N-SF6HT", "Schott"),
        ("S-BSL7", "Ohara"),
        ("E-FD1", "Hoya"),
        ("H-K9L", "CDGM"),
    }
    for path in sorted(LENSES.glob("*.*")):
        if path.suffix in (".toml", ".dat", ".zmx"):
            for s in load_lens(path).surfaces:
                if s.medium.kind == "catalog":
                    names.add((s.medium.name, s.medium.catalog))
    return sorted(names)


def _sample():
    rng = random.Random(13)
    table = catalog.all_glasses()
    assert len(table) > 600  # all four catalogs
    shipped = set(_shipped_glasses())
    assert {("N-BAF10", "Schott"), ("N-SF10", "Schott"), ("N-SK4", "Schott")} <= shipped
    return sorted({(m.name, m.catalog) for m in rng.sample(table, 220)} | shipped)


def test_table_reproduces_opticalglass_indices():
    """Our formulas and stored coefficients against opticalglass's calc_rindex at five wavelengths,
    for a random sample of 220 glasses plus every glass the shipped lenses use. Measured: no
    difference at all (the same float64 operations in the same order, the coefficients stored with
    repr); the bound allows two ulps, in case numpy's sqrt or the order changes."""
    worst, count = 0.0, 0
    for name, cat in _sample():
        count += 1
        ours = catalog.glass(name, cat)
        ref = np.array([_reference_glass(ours).calc_rindex(w) for w in WAVELENGTHS_NM], np.float64)
        got = dispersion.refractive_index(ours, WAVELENGTHS_NM)
        worst = max(worst, float(np.max(np.abs(got - ref))))
    assert count >= 220 and worst <= 9e-16, worst


def test_catalog_n_d_and_V_d_agree_with_the_formula():
    """The table's catalog n_d equals its formula at 587.5618 nm to the catalog's 5 decimals (the
    measured worst is 1.05e-5, a CDGM glass), and its V_d equals (n_d−1)/(n_F−n_C) of the formula
    to the catalog's rounding: Ohara states V_d to one decimal (measured worst 0.19 %, S-NPH4:
    20.4 listed, 20.36 computed); Schott, whose V_d has two decimals, to 0.02 %."""
    worst_n, worst_v, worst_v_schott = 0.0, 0.0, 0.0
    for m in catalog.all_glasses():
        n_d, n_F, n_C = dispersion.refractive_index(m, [587.5618, 486.1327, 656.2725])
        worst_n = max(worst_n, abs(n_d - m.n_d))
        error_v = abs((n_d - 1) / (n_F - n_C) / m.V_d - 1)
        worst_v = max(worst_v, error_v)
        if m.catalog == "Schott":
            worst_v_schott = max(worst_v_schott, error_v)
    assert worst_n < 1.5e-5 and worst_v < 2.5e-3 and worst_v_schott < 2.5e-4


@pytest.mark.parametrize(
    "name, cat, n_d",
    [("N-BK7", "Schott", 1.5168), ("S-BSL7", "Ohara", 1.51633), ("BSC7", "Hoya", 1.5168), ("H-K9L", "CDGM", 1.5168)],
)
def test_each_catalog_formula_gives_the_datasheet_n_d(name, cat, n_d):
    """One crown per catalog (each maker's BK7 equivalent): n at the d line matches the datasheet's
    n_d to its five decimals."""
    assert float(catalog.glass(name, cat).index(587.5618)) == pytest.approx(n_d, abs=1e-5)


def test_numpy_and_drjit_give_the_same_index():
    """The same formula in a Dr.Jit kernel: float64 arrays agree to rounding, float32 (what the ray
    kernel uses) to 1e-7 relative (measured 6e-8)."""
    from drjit.llvm import Float, Float64

    from lenssim.lens.xp import dr_math

    lam = np.linspace(380.0, 780.0, 81)
    xp = dr_math("llvm")
    for medium in (
        catalog.glass("N-SF6HT"),
        catalog.glass("S-LAH79"),
        catalog.glass("E-FD1"),
        catalog.glass("H-ZF52"),
        media.model_glass(1.6, 40.0),
        media.AIR,
    ):
        ref = dispersion.refractive_index(medium, lam)
        got64 = np.asarray(dispersion.refractive_index(medium, Float64(lam), xp), np.float64)
        got32 = np.asarray(dispersion.refractive_index(medium, Float(lam), xp), np.float64)
        np.testing.assert_allclose(got64, ref, rtol=2e-15, atol=0)
        np.testing.assert_allclose(got32, ref, rtol=1.5e-7, atol=0)


@pytest.mark.parametrize("n_d, V_d", [(1.5168, 64.17), (1.8052, 25.36), (1.4338, 95.1)])
def test_model_glass_has_its_n_d_and_V_d(n_d, V_d):
    m = media.medium_from_spec({"n_d": n_d, "V_d": V_d})
    n_d_got, n_F, n_C = dispersion.refractive_index(m, [587.5618, 486.1327, 656.2725])
    assert n_d_got == pytest.approx(n_d, abs=1e-14)
    assert (n_d_got - 1) / (n_F - n_C) == pytest.approx(V_d, rel=1e-12)


def test_model_glass_without_dispersion_is_constant():
    m = media.medium_from_spec({"n_d": 1.7, "V_d": math.inf})
    np.testing.assert_array_equal(dispersion.refractive_index(m, WAVELENGTHS_NM), np.full(5, 1.7))


@pytest.mark.parametrize(
    "spec, name, cat",
    [
        ("N-BK7", "N-BK7", "Schott"),
        ("n-bk7", "N-BK7", "Schott"),
        ("NBK7", "N-BK7", "Schott"),
        ("S-FSL 5", "S-FSL5", "Ohara"),
        ("s-fsl5", "S-FSL5", "Ohara"),
        ({"glass": "F2", "catalog": "cdgm"}, "F2", "CDGM"),
        ({"glass": "F2", "catalog": "SCHOTT"}, "F2", "Schott"),
    ],
)
def test_glass_names_are_found(spec, name, cat):
    m = media.medium_from_spec(spec, "x.toml", "surfaces[0].medium")
    assert (m.kind, m.name, m.catalog) == ("catalog", name, cat)


def test_air_in_any_case():
    assert media.medium_from_spec("Air") is media.AIR
    assert dispersion.refractive_index(media.AIR, 500.0) == 1.0


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            "N-BK8",
            'lenses/x.toml: surfaces[3].medium: unknown glass "N-BK8" in the Schott, Ohara, Hoya, CDGM catalogs '
            "(nearest: N-BK7, N-SSK8, N-LAK8, N-FK58, N-BK10; or give { n_d, V_d })",
        ),
        (
            {"glass": "N-BK7", "catalog": "Ohara"},
            'lenses/x.toml: surfaces[3].medium: unknown glass "N-BK7" in the Ohara '
            "catalog (nearest: S-BSL7, S-NBH57, S-BSM71, S-BAH27; "
            "or give { n_d, V_d })",
        ),
        (
            "F2",
            'lenses/x.toml: surfaces[3].medium: glass "F2" is in several catalogs: Schott (F2) and CDGM (F2) '
            '(give the catalog: { glass = "F2", catalog = "Schott" })',
        ),
        (
            {"glass": "F2", "catalog": "Zeiss"},
            'lenses/x.toml: surfaces[3].medium: unknown glass catalog "Zeiss" (one of Schott, Ohara, Hoya, CDGM)',
        ),
        (
            {"nd": 1.5, "V_d": 60},
            'lenses/x.toml: surfaces[3].medium.nd: unknown key (did you mean "n_d"? a medium '
            "table holds glass and catalog, or n_d and V_d)",
        ),
        (
            {"n_d": 1.5},
            "lenses/x.toml: surfaces[3].medium.V_d: missing: a model glass needs n_d and V_d "
            "(V_d = inf: no dispersion)",
        ),
        ({"n_d": 0.9, "V_d": 60}, "lenses/x.toml: surfaces[3].medium.n_d: must be 1 ≤ n_d ≤ 4 (got 0.9)"),
        (
            {"n_d": 1.5, "V_d": -3},
            "lenses/x.toml: surfaces[3].medium.V_d: must be >= 1, or inf for no dispersion (got -3)",
        ),
        # found by hypothesis: a subnormal V_d made the Cauchy fit's B overflow float64
        (
            {"n_d": 1.5, "V_d": 2.2250738585e-313},
            "lenses/x.toml: surfaces[3].medium.V_d: must be >= 1, or inf for no dispersion (got 2.22507e-313)",
        ),
        ({"n_d": math.nan, "V_d": 50}, "lenses/x.toml: surfaces[3].medium.n_d: must be 1 ≤ n_d ≤ 4 (got nan)"),
        ({"n_d": "1.5", "V_d": 50}, "lenses/x.toml: surfaces[3].medium.n_d: must be a number (got '1.5')"),
        (
            7,
            'lenses/x.toml: surfaces[3].medium: must be "air", a glass name, { glass, catalog } or { n_d, V_d } '
            "(got int)",
        ),
    ],
)
def test_bad_media_say_what_is_wrong(spec, message):
    with pytest.raises(ConfigError) as err:
        media.medium_from_spec(spec, "lenses/x.toml", "surfaces[3].medium")
    assert str(err.value) == message
