"""Lens readers: the three formats of one lens give one prescription; rayoptics' own Zemax reader
agrees with ours on the shipped files and on a real-world file; the shipped lenses load,
validate and have their nominal focal lengths (by an independent ABCD-matrix trace)."""

from __future__ import annotations

import codecs
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from lenssim.base.errors import ConfigError
from lenssim.lenssystem import catalog, media
from lenssim.lenssystem.prescription import Prescription, Surface
from lenssim.lenssystem.readers import load_lens, read_pbrt_lens

LENSES = Path(__file__).resolve().parents[2] / "lenses"
RAYOPTICS_SAMPLE = "zemax/tests/US00583336-2-scaled.zmx"  # Rudolph's Planar, US 583,336, as rayoptics ships it


# ----------------------------------------------------------------------------- writers (test only)
def _medium_toml(m) -> str:
    if m.kind == "air":
        return '"air"'
    if m.kind == "catalog":
        return f'{{ glass = "{m.name}", catalog = "{m.catalog}" }}'
    return f"{{ n_d = {m.n_d!r}, V_d = {'inf' if math.isinf(m.V_d) else repr(m.V_d)} }}"


def to_toml(lens: Prescription) -> str:
    # TOML basic strings take JSON's escapes (a citation may quote a title)
    out = ["[lens]", f"name = {json.dumps(lens.name)}", f"citation = {json.dumps(lens.citation)}", 'units = "mm"']
    for s in lens.surfaces:
        out += [
            "",
            "[[surfaces]]",
            f"radius_mm = {s.radius_mm!r}",
            f"thickness_mm = {s.thickness_mm!r}",
            f"medium = {_medium_toml(s.medium)}",
            f"semi_diameter_mm = {s.semi_diameter_mm!r}",
            f"conic = {s.conic!r}",
            f"aspheric = [{', '.join(map(repr, s.aspheric))}]",
            f"stop = {'true' if s.is_stop else 'false'}",
        ]
    return "\n".join(out) + "\n"


def to_zmx(lens: Prescription, unit: str = "MM", mm_per_unit: float = 1.0) -> str:
    k = 1.0 / mm_per_unit
    out = [
        "VERS 140124 258 36214",
        "MODE SEQ",
        f"NAME {lens.name}",
        f"UNIT {unit} X W X CM MR CPMM",
        "GCAT SCHOTT OHARA HOYA CDGM",
        "SURF 0",
        "  TYPE STANDARD",
        "  CURV 0.0",
        "  DISZ INFINITY",
    ]
    for i, s in enumerate(lens.surfaces, start=1):
        out += [f"SURF {i}"] + (["  STOP"] if s.is_stop else [])
        out += [
            f"  TYPE {'EVENASPH' if s.aspheric else 'STANDARD'}",
            f'  CURV {repr(0.0 if s.radius_mm == 0 else 1.0 / (s.radius_mm * k))} 0 0 0 0 ""',
            f"  DISZ {s.thickness_mm * k!r}",
        ]
        if s.medium.kind == "catalog":
            out.append(f"  GLAS {s.medium.name} 0 0 1.5 40 0 0 0 0 0 0")
        elif s.medium.kind == "model":
            out.append(
                f"  GLAS ___BLANK 1 0 {s.medium.n_d!r} {0 if math.isinf(s.medium.V_d) else s.medium.V_d!r} 0 0 0 0 0 0"
            )
        out += [f'  DIAM {s.semi_diameter_mm * k!r} 1 0 0 1 ""', f"  CONI {s.conic!r}"]
        if s.aspheric:
            out.append("  PARM 1 0")
            out += [f"  PARM {j} {a * k ** (1 - 2 * j)!r}" for j, a in enumerate(s.aspheric, start=2)]
    out += [f"SURF {len(lens.surfaces) + 1}", "  TYPE STANDARD", "  CURV 0.0", "  DISZ 0"]
    return "\r\n".join(out) + "\r\n"


def to_dat(lens: Prescription) -> str:
    rows = [f"# {lens.citation}"]
    for s in lens.surfaces:
        index = 0 if s.is_stop else (1 if s.medium.kind == "air" else s.medium.n_d)
        rows.append(f"{s.radius_mm!r}\t{s.thickness_mm!r}\t{index!r}\t{2 * s.semi_diameter_mm!r}")
    return "\n".join(rows) + "\n"


def assert_same_surfaces(a: Prescription, b: Prescription, rel: float = 0.0):
    """Surfaces equal in every field but ``where`` (radii, which Zemax stores as curvatures, and
    unit-converted lengths to ``rel``)."""
    assert len(a.surfaces) == len(b.surfaces)
    for i, (s, t) in enumerate(zip(a.surfaces, b.surfaces, strict=True)):
        ts, tt = s.truth(), t.truth()
        for key in ("radius_mm", "thickness_mm", "semi_diameter_mm"):
            assert ts.pop(key) == pytest.approx(tt.pop(key), rel=rel, abs=0), (i, key)
        asp_s, asp_t = ts.pop("aspheric"), tt.pop("aspheric")
        np.testing.assert_allclose(asp_s, asp_t, rtol=max(rel, 1e-15), atol=0)
        assert ts == tt, i


# ----------------------------------------------------------------------------- the three formats
def test_dat_toml_and_zmx_of_the_same_lens_are_equal(tmp_path):
    """The pbrt double Gauss, written as lenssim TOML and as Zemax (model glasses, V_d = 0 there),
    reads back to the same surfaces; the TOML exactly, the Zemax to the last bit of 1/(1/R)."""
    dat = load_lens(LENSES / "dgauss.50mm.dat")
    (tmp_path / "dg.toml").write_text(to_toml(dat))
    (tmp_path / "dg.zmx").write_text(to_zmx(dat))
    (tmp_path / "dg.dat").write_text(to_dat(dat))
    assert_same_surfaces(dat, load_lens(tmp_path / "dg.toml"))
    assert_same_surfaces(dat, load_lens(tmp_path / "dg.zmx"), rel=1e-15)
    assert_same_surfaces(dat, load_lens(tmp_path / "dg.dat"))
    assert [s.is_stop for s in dat.surfaces].index(True) == 5


def _aspheric_lens() -> Prescription:
    """A singlet with a catalog glass, a conic and even aspheric terms (A4, A6, A8), and a flat stop."""
    glass = catalog.glass("S-LAH79", "Ohara")
    return Prescription(
        "asph",
        (
            Surface(0.0, 2.0, media.AIR, 6.0, is_stop=True),
            Surface(12.5, 4.0, glass, 7.0, conic=-0.8, aspheric=(-2.5e-5, 3.0e-7, -1.5e-9)),
            Surface(-60.0, 10.0, media.AIR, 7.0, aspheric=(1.0e-5,)),
        ),
    )


@pytest.mark.parametrize("unit, mm", [("MM", 1.0), ("CM", 10.0), ("IN", 25.4), ("METER", 1000.0)])
def test_zmx_evenasph_catalog_glass_and_units(tmp_path, unit, mm):
    """EVENASPH PARM 2.. as A4.., CONI, a catalog glass through GCAT, and every lens unit
    converted to millimetres (A_2i scales as mm^(1−2i))."""
    lens = _aspheric_lens()
    (tmp_path / "a.toml").write_text(to_toml(lens))
    (tmp_path / "a.zmx").write_text(to_zmx(lens, unit, mm))
    assert_same_surfaces(lens, load_lens(tmp_path / "a.toml"))
    assert_same_surfaces(lens, load_lens(tmp_path / "a.zmx"), rel=4e-16 if mm == 1 else 1e-14)


def test_zmx_in_utf16_as_opticstudio_writes_it(tmp_path):
    lens = _aspheric_lens()
    text = to_zmx(lens)
    (tmp_path / "le.zmx").write_bytes(codecs.BOM_UTF16_LE + text.encode("utf-16-le"))
    (tmp_path / "nobom.zmx").write_bytes(text.encode("utf-16-le"))
    (tmp_path / "latin1.zmx").write_bytes(text.replace("NAME asph", "NAME Ø 25 mm").encode("latin-1"))
    for name in ("le.zmx", "nobom.zmx", "latin1.zmx"):
        assert_same_surfaces(lens, load_lens(tmp_path / name), rel=4e-16)


def test_suffix_is_matched_in_any_case(tmp_path):
    (tmp_path / "A.ZMX").write_text(to_zmx(_aspheric_lens()))
    assert load_lens(tmp_path / "A.ZMX").name == "A"


def test_pbrt_columns_mean_what_pbrt_says(tmp_path):
    path = tmp_path / "p.dat"
    path.write_text(
        "# My lens\n# after somebody\n#\n# radius thickness index aperture\n"
        "25 4 1.6 20  # comment after numbers\n-80 2 1 20\n\n0 3 0 14\n-30 1 1.0 16\n"
    )
    lens = read_pbrt_lens(path, "p.dat")
    assert lens.citation == "My lens; after somebody"
    assert [s.radius_mm for s in lens.surfaces] == [25, -80, 0, -30]
    assert [s.semi_diameter_mm for s in lens.surfaces] == [10, 10, 7, 8]
    assert [s.is_stop for s in lens.surfaces] == [False, False, True, False]
    assert [s.medium.kind for s in lens.surfaces] == ["model", "air", "air", "air"]
    glass = lens.surfaces[0].medium
    assert (glass.n_d, glass.V_d) == (1.6, math.inf)
    np.testing.assert_array_equal(glass.index(np.array([400.0, 700.0])), [1.6, 1.6])  # no dispersion
    assert [s.where for s in lens.surfaces] == ["line 5", "line 6", "line 8", "line 9"]


def test_toml_defaults_and_names(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text(
        '[[surfaces]]\nradius_mm = 20\nthickness_mm = 3\nmedium = "N-BK7"\nsemi_diameter_mm = 8\n'
        "stop = true\naspheric = [1e-5, 0.0, 0]\n[[surfaces]]\nradius_mm = -40\nthickness_mm = 30\n"
        "semi_diameter_mm = 8\n"
    )
    lens = load_lens(path, "plain.toml")
    assert (lens.name, lens.source, lens.citation) == ("plain", "plain.toml", "")
    first, second = lens.surfaces
    assert first.aspheric == (1e-5,) and first.conic == 0.0 and first.is_stop
    assert second.medium is media.AIR and not second.is_stop
    assert first.where == "surfaces[0]"
    assert load_lens(LENSES / "dgauss50.toml").name == "Double Gauss 50 mm f/2"


# ----------------------------------------------------------------------------- rayoptics
def _rayoptics_surfaces(path: Path):
    """(radius, thickness, n_d, semi-diameter) per lens surface, as rayoptics' zmx reader has it."""
    pytest.importorskip("rayoptics")
    from rayoptics.zemax.zmxread import read_lens_file

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        opm, info = read_lens_file(path, encoding=("utf-8", "utf-16"))
    sm = opm["seq_model"]
    rows = []
    for ifc, gap in zip(sm.ifcs[1:-1], sm.gaps[1:], strict=True):
        rows.append((ifc.profile.r, gap.thi, float(gap.medium.rindex(587.5618)), ifc.max_aperture))
    return rows, sm.stop_surface, info


@pytest.mark.parametrize("name", ["ac254-050-a.zmx", "la1131.zmx"])
def test_rayoptics_reads_the_shipped_zmx_files_as_we_do(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # rayoptics writes zmx_read_lens.log into the working folder
    ours = load_lens(LENSES / name)
    theirs, stop, info = _rayoptics_surfaces(LENSES / name)
    assert info[1] == {}  # rayoptics found every glass in the catalog (no substitutes)
    assert len(theirs) == len(ours.surfaces)
    for s, (r, t, n, sd) in zip(ours.surfaces, theirs, strict=True):
        assert s.radius_mm == pytest.approx(r, rel=1e-15, abs=0)
        assert s.thickness_mm == t and s.semi_diameter_mm == sd
        assert float(s.medium.index(587.5618)) == pytest.approx(n, abs=1e-15)
    # rayoptics ignores STOP on the first surface (SequentialModel.set_stop wants > 2 interfaces
    # when it is read); ours is there
    assert stop is None and ours.surfaces[0].is_stop


def test_rayoptics_and_we_read_a_real_world_zmx_alike(tmp_path, monkeypatch):
    """US 583,336 (Rudolph's Planar) as rayoptics ships it: OpticStudio's keywords (FLAP, PZUP
    pickups, solves, MAZH, …) ignored, surfaces and glasses (Schott, GCAT) read the same."""
    ro = pytest.importorskip("rayoptics")
    path = Path(ro.__file__).parent / RAYOPTICS_SAMPLE
    monkeypatch.chdir(tmp_path)
    ours = load_lens(path, "US00583336-2-scaled.zmx")
    theirs, stop, _ = _rayoptics_surfaces(path)
    assert len(theirs) == len(ours.surfaces) == 12
    for s, (r, t, n, _sd) in zip(ours.surfaces, theirs, strict=True):
        assert s.radius_mm == pytest.approx(r, rel=1e-15, abs=0)
        assert s.thickness_mm == pytest.approx(t, rel=1e-15)
        assert float(s.medium.index(587.5618)) == pytest.approx(n, abs=1e-15)
    # the front half's semi-diameters as rayoptics reads them; the rear half's DIAM lines are
    # pickups (solve type 2), which rayoptics skips (it leaves 1.0) and we read as the value
    # OpticStudio wrote: the Planar is symmetric about its stop, so they mirror the front half
    sd = [s.semi_diameter_mm for s in ours.surfaces]
    assert sd[:7] == [t[3] for t in theirs[:7]] and [t[3] for t in theirs[7:]] == [1.0] * 5
    assert sd[7:12] == sd[5:0:-1]
    assert stop == 1 + [s.is_stop for s in ours.surfaces].index(True)
    assert ours.citation.startswith("Original Double Gauss From U.S. Patent 583336")


# ----------------------------------------------------------------------------- shipped lenses
def _abcd_efl_mm(lens: Prescription, wavelength_nm: float = 587.5618) -> float:
    """EFL from the product of refraction and transfer matrices (reduced angles), independent of
    lenssim.lenssystem.paraxial: M = R_N·T_{N−1}·…·T_1·R_1, EFL = −1/C."""
    n = lens.indices(wavelength_nm)
    m = np.eye(2)
    for i, s in enumerate(lens.surfaces):
        refraction = np.array([[1.0, 0.0], [-(n[i + 1] - n[i]) * s.curvature_per_mm, 1.0]])
        m = refraction @ m
        if i < len(lens.surfaces) - 1:
            m = np.array([[1.0, s.thickness_mm / n[i + 1]], [0.0, 1.0]]) @ m
    return -1.0 / m[1, 0]


#: Nominal focal lengths (mm) as the sources state them, and how far the traced EFL may be off.
NOMINAL_EFL_MM = {
    "dgauss.50mm.dat": (50.0, 0.01),
    "dgauss50.toml": (50.0, 0.01),
    "wide.22mm.dat": (22.0, 0.005),
    "telephoto.250mm.dat": (250.0, 0.005),
    "cooke-triplet.toml": (100.0, 0.005),
    "ac254-050-a.zmx": (50.0, 0.005),
    "la1131.zmx": (50.0, 0.005),
    "asphere-pcx-50.toml": (50.0, 1e-9),
}


def test_every_shipped_lens_is_listed():
    shipped = sorted(p.name for p in LENSES.iterdir() if p.suffix in (".toml", ".dat", ".zmx"))
    assert shipped == sorted(NOMINAL_EFL_MM)


@pytest.mark.parametrize("name", sorted(NOMINAL_EFL_MM))
def test_shipped_lens_loads_cites_its_source_and_has_its_focal_length(name):
    """Every shipped lens passes validation, cites its source and has its nominal focal length
    (traced: dgauss 50.36, wide 22.02, telephoto 249.57, triplet 99.91, AC254-050-A 50.17,
    LA1131 49.92 mm)."""
    lens = load_lens(LENSES / name, f"lenses/{name}")
    assert lens.source == f"lenses/{name}" and len(lens.citation) > 20
    nominal, tolerance = NOMINAL_EFL_MM[name]
    assert _abcd_efl_mm(lens) == pytest.approx(nominal, rel=tolerance)


def test_shipped_lenses_name_real_glasses_where_the_source_does():
    doublet = [s.medium for s in load_lens(LENSES / "ac254-050-a.zmx").surfaces[:2]]
    assert [(m.kind, m.name, m.catalog) for m in doublet] == [
        ("catalog", "N-BAF10", "Schott"),
        ("catalog", "N-SF10", "Schott"),
    ]
    singlet = load_lens(LENSES / "la1131.zmx").surfaces[0].medium
    assert (singlet.name, singlet.catalog) == ("N-BK7", "Schott")
    dgauss = load_lens(LENSES / "dgauss50.toml")
    assert [s.medium.V_d for s in dgauss.surfaces if s.medium.kind == "model"] == [47.1, 47.1, 30.1, 38.0, 57.3, 48.0]
    # the pbrt version of the same lens: same geometry and n_d, no dispersion
    pbrt = load_lens(LENSES / "dgauss.50mm.dat")
    for a, b in zip(pbrt.surfaces, dgauss.surfaces, strict=True):
        assert (a.radius_mm, a.thickness_mm, a.semi_diameter_mm, a.is_stop) == (
            b.radius_mm,
            b.thickness_mm,
            b.semi_diameter_mm,
            b.is_stop,
        )
        assert a.medium.n_d == b.medium.n_d


def test_the_file_is_named_as_the_user_named_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("sub").mkdir()
    Path("sub/x.dat").write_text("30 5 1.5 20\n")
    with pytest.raises(ConfigError) as err:
        load_lens("sub/x.dat")
    assert str(err.value).startswith("sub/x.dat: ") and str(tmp_path) not in str(err.value)
