"""Bad lens files: each gives one line naming the file as the user named it, the line or the
surface, what is wrong and what is allowed (a ConfigError; the CLI prints it and exits 2)."""

from __future__ import annotations

import pytest

from lenssim.base.errors import ConfigError
from lenssim.lenssystem.readers import load_lens

SINGLET = """[[surfaces]]
radius_mm = {r1}
thickness_mm = {t}
medium = {glass}
semi_diameter_mm = {sd}
conic = {k}
stop = {stop}

[[surfaces]]
radius_mm = -50
thickness_mm = {last}
semi_diameter_mm = 10
"""


def singlet(r1=30, t=5.0, glass='"N-BK7"', sd=10, k=0, stop="true", last=40):
    return SINGLET.format(r1=r1, t=t, glass=glass, sd=sd, k=k, stop=stop, last=last)


ZMX_HEAD = "MODE SEQ\nUNIT MM X W X CM MR CPMM\nGCAT SCHOTT\nSURF 0\n  TYPE STANDARD\n  DISZ INFINITY\n"
S1 = 'SURF 1\n  STOP\n  TYPE STANDARD\n  CURV 0.04\n  DISZ 5\n  GLAS N-BK7 0 0 1.5 40\n  DIAM 10 1 0 0 1 ""\n'
S2 = 'SURF 2\n  TYPE STANDARD\n  CURV -0.01\n  DISZ 40\n  DIAM 10 1 0 0 1 ""\n'
IMAGE = "SURF 3\n  TYPE STANDARD\n  CURV 0\n"


def zmx(body=S1 + S2, image=IMAGE, head=ZMX_HEAD):
    return head + body + image


CENTRED = "which lenssim does not support (it traces centred, rotationally symmetric lenses)"

CASES = [
    # the list: crossing surfaces, a semi-diameter larger than its radius, an unknown glass, no stop
    (
        "cross.toml",
        singlet(r1=20, t=1.0, sd=10),
        "cross.toml: surfaces[1]: this surface crosses the one before it (surfaces[0]): at height 10 mm it lies "
        "2.69 mm in front of it, inside both clear apertures (surfaces must follow each other; increase the "
        "thickness before it or reduce the semi-diameters)",
    ),
    (
        "sd.toml",
        singlet(r1=8, t=6.0),
        "sd.toml: surfaces[0]: semi-diameter 10 mm is larger than |radius| 8 mm: a sphere ends there (the "
        "semi-diameter must be ≤ 8 mm)",
    ),
    (
        "conic.toml",
        singlet(r1=20, t=6.0, k=4),
        "conic.toml: surfaces[0]: semi-diameter 10 mm is larger than 8.94427 mm, where this conic (radius 20 mm, "
        "conic 4) ends: 1 − (1+k)·c²·h² < 0 beyond it (the semi-diameter must be ≤ 8.94427 mm)",
    ),
    (
        "glass.toml",
        singlet(glass='"N-BK8"'),
        'glass.toml: surfaces[0].medium: unknown glass "N-BK8" in the Schott, Ohara, Hoya, CDGM catalogs (nearest: '
        "N-BK7, N-SSK8, N-LAK8, N-FK58, N-BK10; or give { n_d, V_d })",
    ),
    (
        "glass.zmx",
        zmx(S1.replace("N-BK7", "BK7") + S2),
        'glass.zmx: line 12: GLAS: unknown glass "BK7" in the Schott catalog (nearest: K7, P-BK7, N-BK7, N-BK7HT, '
        "N-BK7HTi; or give GLAS ___BLANK 1 0 n_d V_d)",
    ),
    (
        "nostop.toml",
        singlet(stop="false"),
        "nostop.toml: no aperture stop (mark exactly one surface as the stop: stop = true)",
    ),
    (
        "nostop.dat",
        "30 5 1.5 20\n-50 40 1 20\n",
        "nostop.dat: no aperture stop (mark exactly one surface as the stop: a pbrt line with radius 0, or STOP in a "
        "Zemax SURF)",
    ),
    (
        "twostops.dat",
        "30 5 1.5 20\n0 2 0 18\n0 10 1 18\n",
        "twostops.dat: line 3: a second aperture stop (the first is at line 2; a lens has exactly one)",
    ),
    # numbers
    ("nan.dat", "30 5 1.5 20\n0 2 0 18\n-50 nan 1 18\n", "nan.dat: line 3: thickness: 'nan' is not a finite number"),
    ("nan.toml", singlet(r1="nan"), "nan.toml: surfaces[0].radius_mm: must be a finite number (got nan)"),
    (
        "negative.dat",
        "30 5 1.5 20\n0 2 0 18\n-50 -3 1 18\n",
        "negative.dat: line 3: the last surface's thickness (its distance to the sensor) is -3 mm (must be ≥ 0; 0 "
        "lets the focus place the sensor)",
    ),
    (
        "zerodiam.dat",
        "30 5 1.5 20\n0 2 0 0\n-50 10 1 18\n",
        "zerodiam.dat: line 2: aperture-diameter: 0 (must be > 0 mm)",
    ),
    ("zerosd.toml", singlet(sd=0), "zerosd.toml: surfaces[0].semi_diameter_mm: must be > 0 (got 0)"),
    ("str.toml", singlet(r1='"30"'), "str.toml: surfaces[0].radius_mm: must be a number (got '30')"),
    # pbrt format
    (
        "cols.dat",
        "30 5 1.5 20\n0 2 0 18\n-50 10 1\n",
        "cols.dat: line 3: expected 4 numbers (radius thickness index aperture-diameter), got 3",
    ),
    (
        "word.dat",
        "30 5 1.5 twenty\n",
        "word.dat: line 1: aperture-diameter: 'twenty' is not a number (radius thickness index aperture-diameter)",
    ),
    (
        "index.dat",
        "30 5 0.5 20\n0 2 0 18\n-50 10 1 18\n",
        "index.dat: line 1: index: 0.5 (0 or 1 for air, > 1 for a glass)",
    ),
    (
        "stopglass.dat",
        "30 5 1.5 20\n0 2 1.5 18\n-50 10 1 18\n",
        "stopglass.dat: line 2: index: 1.5 after the aperture stop "
        "(radius 0 is the stop, which is in air: index 0 or 1)",
    ),
    ("empty.dat", "# nothing\n", "empty.dat: no surfaces (a lens needs at least one refracting surface and a stop)"),
    # lenssim TOML
    (
        "key.toml",
        singlet().replace("thickness_mm = 5.0", "thickness = 5.0"),
        "key.toml: surfaces[0].thickness: unknown key (did you mean 'thickness_mm'?); allowed here: aspheric, conic, "
        "medium, radius_mm, semi_diameter_mm, stop, thickness_mm",
    ),
    (
        "top.toml",
        '[lense]\nname = "x"\n',
        "top.toml: lense: unknown key (did you mean 'lens'?); allowed here: lens, surfaces",
    ),
    (
        "units.toml",
        '[lens]\nunits = "cm"\n' + singlet(),
        "units.toml: lens.units: must be \"mm\" (got 'cm'); every length of a lenssim lens file is in millimetres",
    ),
    (
        "nosurf.toml",
        '[lens]\nname = "x"\n',
        "nosurf.toml: surfaces: missing: a lens lists its surfaces as [[surfaces]] tables, object side first",
    ),
    (
        "missing.toml",
        "[[surfaces]]\nradius_mm = 1\nthickness_mm = 1\n",
        "missing.toml: surfaces[0].semi_diameter_mm: missing (every surface has radius_mm, thickness_mm and "
        "semi_diameter_mm)",
    ),
    (
        "asph.toml",
        singlet() + "aspheric = [1, 2, 3, 4, 5, 6, 7, 8]\n",
        "asph.toml: surfaces[1].aspheric: must be a list of at most 7 numbers, A4 … A16",
    ),
    ("stopint.toml", singlet(stop=1), "stopint.toml: surfaces[0].stop: must be true or false (got 1)"),
    (
        "model.toml",
        singlet(glass="{ n_d = 1.5 }"),
        "model.toml: surfaces[0].medium.V_d: missing: a model glass needs n_d and V_d (V_d = inf: no dispersion)",
    ),
    ("syntax.toml", "[[surfaces]]\nradius_mm = = 30\n", "syntax.toml:2:13: malformed TOML: Invalid value"),
    ("latin.toml", b'[lens]\nname = "\xd8"\n', "latin.toml: is not UTF-8 text (byte 15 is 0xd8)"),
    # Zemax: what changes the optics and lenssim cannot honour
    (
        "coordbrk.zmx",
        zmx(
            S1 + "SURF 2\n  TYPE COORDBRK\n  PARM 3 5\n" + S2.replace("SURF 2", "SURF 3"),
            IMAGE.replace("SURF 3", "SURF 4"),
        ),
        "coordbrk.zmx: line 15: TYPE COORDBRK: surface 2 is of a type lenssim does not trace (only STANDARD and "
        "EVENASPH; tilts and decenters, COORDBRK, are not supported)",
    ),
    (
        "r2.zmx",
        zmx(S1 + S2.replace("STANDARD", "EVENASPH") + "  PARM 1 1e-3\n  PARM 2 1e-5\n"),
        "r2.zmx: line 19: PARM 1 = 0.001: the r² term of an EVENASPH surface is not supported (lenssim's aspheric "
        "terms start at r⁴; fold it into CURV, or set it to 0)",
    ),
    (
        "mirror.zmx",
        zmx(S1 + S2 + "  GLAS MIRROR 0 0 1.5 40\n"),
        "mirror.zmx: line 19: GLAS MIRROR: surface 2 is a mirror (lenssim traces refracting lenses only)",
    ),
    (
        "tilt.zmx",
        zmx(S1 + S2 + "  SCBD 1 0 0 0 0 9.0E+1 0 0\n"),
        f"tilt.zmx: line 19: SCBD: surface 2 is tilted or decentred, {CENTRED}",
    ),
    (
        "sqap.zmx",
        zmx(S1 + S2 + "  SQAP 5 5 0\n"),
        f"sqap.zmx: line 19: SQAP: surface 2 has a rectangular aperture, {CENTRED}",
    ),
    (
        "annular.zmx",
        zmx(S1 + S2 + "  CLAP 2 8 0\n"),
        "annular.zmx: line 19: CLAP: an annular aperture (inner radius 2) is not supported "
        "(only a circular one: CLAP 0 r)",
    ),
    (
        "dpgf.zmx",
        zmx(S1.replace("GLAS N-BK7 0 0 1.5 40", "GLAS ___BLANK 1 0 1.6 40 0.01 0 0") + S2),
        "dpgf.zmx: line 12: GLAS ___BLANK: a partial-dispersion offset ΔPgF = 0.01 is not supported (lenssim's model "
        "glass has n_d and V_d only: set it to 0)",
    ),
    (
        "unit.zmx",
        zmx().replace("UNIT MM", "UNIT FT"),
        "unit.zmx: line 2: UNIT FT: unknown lens unit (one of MM, CM, IN, INCH, METER, M)",
    ),
    (
        "nsc.zmx",
        zmx().replace("MODE SEQ", "MODE NSC"),
        "nsc.zmx: line 1: MODE NSC: only sequential files (MODE SEQ) are read",
    ),
    (
        "short.zmx",
        ZMX_HEAD + S1,
        "short.zmx: 2 SURF blocks: a lens file has the object surface, at least one lens surface and the image surface",
    ),
    (
        "curved.zmx",
        zmx(image=IMAGE.replace("CURV 0", "CURV 0.01")),
        "curved.zmx: line 19: the image surface (SURF 3) is curved (lenssim's sensor is flat: CURV 0)",
    ),
    (
        "infinite.zmx",
        zmx(S1 + S2.replace("DISZ 40", "DISZ INFINITY")),
        "infinite.zmx: line 17: DISZ INFINITY on surface 2 (only the object surface may be infinitely thick)",
    ),
    ("word.zmx", zmx(S1 + S2.replace("CURV -0.01", "CURV x")), "word.zmx: line 16: CURV: 'x' is not a number"),
    (
        "stopobj.zmx",
        zmx(S1.replace("  STOP\n", "") + S2).replace("SURF 0\n", "SURF 0\n  STOP\n"),
        "stopobj.zmx: line 5: STOP on the object surface (the stop must be a lens surface)",
    ),
    (
        "sdzmx.zmx",
        zmx(S1.replace("CURV 0.04", "CURV 0.2") + S2),
        "sdzmx.zmx: line 7 (SURF 1): semi-diameter 10 mm is larger than |radius| 5 mm: a sphere ends there (the "
        "semi-diameter must be ≤ 5 mm)",
    ),
    # the file itself
    ("lens.len", "x", "lens.len: unknown lens file type '.len' (one of .toml, .dat, .zmx)"),
]


@pytest.mark.parametrize("name, content, message", CASES, ids=[c[0] for c in CASES])
def test_bad_lens_gives_one_line(tmp_path, monkeypatch, name, content, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(ConfigError) as err:
        load_lens(name)
    assert str(err.value) == message
    assert "\n" not in str(err.value) and str(tmp_path) not in str(err.value)


def test_harmless_zemax_keywords_and_zero_tilts_are_accepted(tmp_path):
    """Comments, wavelengths, fields, drawing options, solves and an all-zero SCBD change nothing."""
    extra = "NOTE 0 a note\nWAVM 1 0.55 1\nYFLN 0 5 10\nFTYP 0 0 3 3 0 0 0\nENPD 10\n"
    body = S1 + "  HIDE 0 0 0 0 0 0 0 0 0 0\n  MIRR 2 0\n  SLAB 1\n  FLAP 0 10 0\n" + S2 + "  SCBD 1 0 0 0 0 0 0 0\n"
    (tmp_path / "ok.zmx").write_text(zmx(body, head=ZMX_HEAD + extra))
    (tmp_path / "plain.zmx").write_text(zmx())
    ok, plain = load_lens(tmp_path / "ok.zmx"), load_lens(tmp_path / "plain.zmx")
    assert [s.truth() for s in ok.surfaces] == [s.truth() for s in plain.surfaces]


def test_clap_replaces_a_larger_diam(tmp_path):
    (tmp_path / "clap.zmx").write_text(zmx(S1 + S2 + "  CLAP 0 8 0\n"))
    assert [s.semi_diameter_mm for s in load_lens(tmp_path / "clap.zmx").surfaces] == [10.0, 8.0]


@pytest.mark.parametrize(
    "what, path, message",
    [
        ("missing", "nofile.toml", "nofile.toml: file not found"),
        ("folder", "folder.dat", "folder.dat: cannot read: is a folder, not a file"),
    ],
)
def test_unreadable_lens_files(tmp_path, monkeypatch, what, path, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder.dat").mkdir()
    with pytest.raises(ConfigError) as err:
        load_lens(path)
    assert str(err.value) == message


def test_a_huge_lens_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with open("big.dat", "wb") as fh:
        fh.truncate((4 << 20) + 1)
    with pytest.raises(ConfigError) as err:
        load_lens("big.dat")
    assert str(err.value) == "big.dat: cannot read: is 4.0 MiB; input files of at most 4 MiB are read"
