"""Property-based tests of the lens loaders (lenssim.lenssystem.readers: .toml, .dat, .zmx): for any
file, ``load_lens`` either returns a prescription or raises a one-line :class:`UserError`; and a
lens it accepts either sets up as a camera (focused, its truth and ``lenssim lens info`` report
written) or is refused the same way, at any f-number and focus distance. Never another
exception, never a warning (the CLI would print it as a second line).

Prescriptions are drawn mostly plausible (radii, thicknesses, glasses, semi-diameters of real
lenses, so that many are accepted and reach the focusing code), with hostile numbers (NaN, ±inf,
0, huge, tiny) mixed in; raw texts and bytes are drawn as well.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lenssim.base.errors import UserError
from lenssim.lenssystem.readers import READERS, load_lens

pytestmark = pytest.mark.filterwarnings("error")

#: The same examples every run (CI must not fail on a lens no commit changed); set
#: LENSSIM_HYPOTHESIS_EXPLORE=1 to draw new ones (how the subnormal V_d of test_media.py was found).
DERANDOMIZE = not os.environ.get("LENSSIM_HYPOTHESIS_EXPLORE")
SETTINGS = settings(
    max_examples=60,
    deadline=None,
    database=None,
    derandomize=DERANDOMIZE,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
HOSTILE = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324])


def sag(radius: float, h: float) -> float:
    """A sphere's sag at height h (mm; 0 for flat)."""
    return 0.0 if radius == 0 else math.copysign(abs(radius) - math.sqrt(radius * radius - h * h), radius)


@st.composite
def lens(draw) -> dict:
    """A lens of 1-5 surfaces that mostly passes the loader: semi-diameters within the radii and
    thicknesses that keep consecutive surfaces apart (so that focusing is reached); then, half
    the time, one of its numbers replaced by a hostile or arbitrary one."""
    count = draw(st.integers(1, 5))
    sd = draw(st.floats(0.5, 30.0))
    surfaces = []
    for _ in range(count):
        flat = draw(st.booleans()) and draw(st.booleans())
        radius = 0.0 if flat else draw(st.floats(1.05, 20.0)) * sd * draw(st.sampled_from([1.0, -1.0]))
        surfaces.append(
            {
                "radius": radius,
                "index": 1.0 if draw(st.booleans()) else draw(st.floats(1.3, 2.4)),
                "abbe": draw(st.floats(15.0, 95.0)),
                "semi_diameter": sd,
                "conic": 0.0,
            }
        )
    for s, after in zip(surfaces, surfaces[1:] + [None], strict=True):
        gap = 0.0 if after is None else max(0.0, sag(s["radius"], sd) - sag(after["radius"], sd))
        s["thickness"] = gap + draw(st.floats(0.05, 60.0))
    if draw(st.booleans()):
        target = draw(st.sampled_from(surfaces))
        field = draw(st.sampled_from(sorted(target)))
        target[field] = draw(st.one_of(HOSTILE, st.floats(allow_nan=True, allow_infinity=True)))
    return {"surfaces": surfaces, "stop": draw(st.integers(0, count - 1))}


def toml_number(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)


def as_toml(spec: dict) -> str:
    out = []
    for i, s in enumerate(spec["surfaces"]):
        medium = (
            '"air"' if s["index"] == 1.0 else f"{{ n_d = {toml_number(s['index'])}, V_d = {toml_number(s['abbe'])} }}"
        )
        out.append(
            f"[[surfaces]]\nradius_mm = {toml_number(s['radius'])}\n"
            f"thickness_mm = {toml_number(s['thickness'])}\nmedium = {medium}\n"
            f"semi_diameter_mm = {toml_number(s['semi_diameter'])}\nconic = {toml_number(s['conic'])}\n"
            f"stop = {'true' if i == spec['stop'] else 'false'}\n"
        )
    return "\n".join(out)


def as_dat(spec: dict) -> str:
    """pbrt's columns (radius thickness index aperture-diameter); the stop is its flat air surface."""
    rows = []
    for i, s in enumerate(spec["surfaces"]):
        radius = 0.0 if i == spec["stop"] else s["radius"]
        index = 0.0 if i == spec["stop"] else s["index"]
        rows.append(f"{radius!r} {s['thickness']!r} {index!r} {2 * s['semi_diameter']!r}")
    return "# drawn by hypothesis\n" + "\n".join(rows) + "\n"


def as_zmx(spec: dict) -> str:
    out = ["MODE SEQ", "UNIT MM X W X CM MR CPMM", "GCAT SCHOTT", "SURF 0", "  TYPE STANDARD", "  DISZ INFINITY"]
    for i, s in enumerate(spec["surfaces"], start=1):
        curv = 0.0 if s["radius"] == 0 else 1.0 / s["radius"]
        out += [
            f"SURF {i}",
            *(["  STOP"] if i - 1 == spec["stop"] else []),
            "  TYPE STANDARD",
            f"  CURV {curv!r}",
            f"  DISZ {s['thickness']!r}",
            f"  CONI {s['conic']!r}",
            *([] if s["index"] == 1.0 else [f"  GLAS ___BLANK 1 0 {s['index']!r} {s['abbe']!r} 0 0 0"]),
            f'  DIAM {s["semi_diameter"]!r} 1 0 0 1 ""',
        ]
    out += [f"SURF {len(spec['surfaces']) + 1}", "  TYPE STANDARD", "  CURV 0"]
    return "\n".join(out) + "\n"


WRITERS = {".toml": as_toml, ".dat": as_dat, ".zmx": as_zmx}
FOCUS_M = st.one_of(st.none(), st.floats(1e-4, 1e4), HOSTILE)
F_NUMBER = st.one_of(st.none(), st.floats(0.3, 64.0), HOSTILE)


def written(folder: Path, name: str, content) -> Path:
    path = folder / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def loaded_or_refused(path: Path):
    """The prescription in ``path``, or None when the loader refused it in one line."""
    try:
        return load_lens(path, source=path.name)
    except UserError as err:
        assert "\n" not in str(err) and path.name in str(err), str(err)
        return None


def set_up_or_refused(prescription, f_number, focus_m) -> None:
    """Focus the lens as a scene camera would and write its truth; a refusal is one line."""
    from lenssim.lenssystem.camera import focus_lens, intrinsics
    from lenssim.lenssystem.truth import system_truth

    if f_number is not None and not (0 < f_number <= 1e4):
        return  # the scene schema refuses it before the lens sees it (camera.f_number's range)
    if focus_m is not None and not (0 < focus_m <= 1e12):
        return  # likewise camera.focus_distance_m
    pitch, pp = (2e-5, 2e-5), (7.5, 5.5)
    try:
        lens = focus_lens(prescription, (610.0, 550.0, 465.0), f_number, focus_m, 16, 12, pitch, pp, source="s.toml")
        K = intrinsics(lens, pitch, pp)
        system_truth(lens, K=K, image_size=(16, 12), pitch_m=pitch)
    except UserError as err:
        assert "\n" not in str(err), str(err)
        assert err.key in ("camera.lens_file", "camera.f_number", "camera.focus_distance_m"), str(err)


@pytest.mark.parametrize("suffix", sorted(READERS))
@SETTINGS
@given(spec=lens(), f_number=F_NUMBER, focus_m=FOCUS_M)
def test_a_drawn_lens_loads_and_sets_up_or_is_refused_in_one_line(suffix, spec, f_number, focus_m):
    with tempfile.TemporaryDirectory() as folder:
        prescription = loaded_or_refused(written(Path(folder), "drawn" + suffix, WRITERS[suffix](spec)))
    if prescription is not None:
        set_up_or_refused(prescription, f_number, focus_m)


@pytest.mark.parametrize("suffix", sorted(READERS))
@SETTINGS
@given(content=st.one_of(st.text(max_size=400), st.binary(max_size=400)))
def test_any_text_or_bytes_is_loaded_or_refused_in_one_line(suffix, content):
    with tempfile.TemporaryDirectory() as folder:
        loaded_or_refused(written(Path(folder), "any" + suffix, content))


@settings(
    max_examples=15,
    deadline=None,
    database=None,
    derandomize=DERANDOMIZE,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(spec=lens(), focus_m=st.one_of(st.none(), st.floats(1e-3, 1e3)))
def test_lens_info_reports_or_refuses_in_one_line(tmp_path, capsys, spec, focus_m):
    """``lenssim lens info`` end to end: exit 0 with a report, or exit 2 with one line."""
    from lenssim.cli import main

    path = written(tmp_path, "drawn.toml", as_toml(spec))
    capsys.readouterr()
    rc = main(["lens", "info", str(path), *([] if focus_m is None else ["--focus-m", repr(focus_m)])])
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    if rc == 0:
        assert out and not lines, err
    else:
        assert rc == 2 and len(lines) == 1 and "Traceback" not in err, (rc, err)
