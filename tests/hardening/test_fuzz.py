"""Property-based fuzzing of scene and sweep files (hypothesis).

Each example takes a valid document (an example scene from scenes/*.toml, the hardening base
scene of :mod:`scene_helpers`, or a sweep from sweeps/*.toml), applies one to three random
mutations anywhere in it (drop, duplicate under a new name, retype, extreme / negative / NaN /
inf / huge values, long and non-ASCII strings, wrong list lengths, tables in place of values,
unknown keys), writes it back with tomli_w and loads it. The property: the loader either
accepts the file, giving a scene whose camera matrices are finite, or refuses it with a
:class:`~lenssim.base.errors.UserError` of one line naming the file; any other exception fails.
A smaller share renders accepted mutants through the CLI at 16×12 px, 1 spp (exit 0 with its
files only under -o, or exit 2 with one line and no file), sweeps go through
``lenssim batch --dry-run``, and ``--set`` items on the scenes' keys through ``scene.load``.

CI runs a small seeded share (derandomized, no example database). A longer run, e.g.
``LENSSIM_FUZZ_EXAMPLES=5000 pytest tests/hardening/test_fuzz.py``, sets the number of scene
examples (sweeps get a fifth of it, renders a hundredth) and draws new random inputs each time
(a failure prints the ``@reproduce_failure`` blob that replays it).
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import shutil
import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scene_helpers as h
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from lenssim import scene as scene_mod
from lenssim.base.errors import ConfigError, UserError
from lenssim.cli import main

LONG_RUN = int(os.environ.get("LENSSIM_FUZZ_EXAMPLES", "0"))
LOAD_EXAMPLES = LONG_RUN or 400
SWEEP_EXAMPLES = max(LONG_RUN // 5, 100)
RENDER_EXAMPLES = max(LONG_RUN // 100, 10)
SET_EXAMPLES = max(LONG_RUN // 5, 150)
#: Seconds one example may take before it counts as a hang (a file must not make lenssim spin).
EXAMPLE_TIMEOUT_S = 60

FUZZ = dict(
    derandomize=not LONG_RUN,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)

SCENE_FILES = sorted((h.REPO / "scenes").glob("*.toml"))
SWEEP_FILES = sorted((h.REPO / "sweeps").glob("*.toml"))

# -- values -----------------------------------------------------------------------------------
EXTREMES = [
    0,
    -1,
    1,
    2,
    3,
    -0.0,
    0.5,
    1e-300,
    5e-324,
    -1e-300,
    1e300,
    -1e300,
    1.7976931348623157e308,
    float("nan"),
    float("inf"),
    float("-inf"),
    2**31,
    2**31 - 1,
    -(2**31),
    2**63 - 1,
    -(2**63),
    65536,
    1 << 20,
    1e6,
    1e9,
    1e12,
]
INT64 = st.integers(min_value=-(2**63), max_value=2**63 - 1)
NON_ASCII = st.text(
    alphabet=st.characters(min_codepoint=0x80, max_codepoint=0x2FFFF, codec="utf-8"), min_size=1, max_size=12
)
LONG_TEXT = st.integers(min_value=200, max_value=5000).map(lambda n: "x" * n)
NAMES = st.sampled_from(
    [
        "pinhole",
        "thinlens",
        "orthographic",
        "weak_perspective",
        "sphere",
        "mesh",
        "rectangle",
        "cube",
        "disk",
        "cylinder",
        "constant",
        "envmap",
        "point",
        "spot",
        "directional",
        "diffuse",
        "bitmap",
        "checkerboard",
        "opencv",
        "fisheye",
        "poly3",
        "ptlens",
        "tca_poly3",
        "axial",
        "warp",
        "rays",
        "RGGB",
        "none",
        "exr",
        "png",
        "zip",
        "auto",
        "path",
        "Au",
        "meshes/torus.ply",
        "xml/cornell.xml",
        "tex.png",
        "qe.csv",
        "sony_icx285al",
        "../scenes/checkerboard.toml",
        "",
        " ",
        "..",
        "/",
        "nan",
    ]
)
TEXT = st.one_of(st.text(max_size=16), NON_ASCII, LONG_TEXT, NAMES)
SCALARS = st.one_of(
    st.sampled_from(EXTREMES), INT64, st.floats(allow_nan=True, allow_infinity=True), st.booleans(), TEXT
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=8,
)
KEYS = st.one_of(st.text(max_size=12), NON_ASCII, NAMES, st.sampled_from(["type", "file", "model", "k1", "scale"]))


# -- mutations --------------------------------------------------------------------------------
def all_paths(node, prefix=()):
    """Every position in the document: a tuple of keys / indices (the root is ``()``)."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from all_paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from all_paths(v, prefix + (i,))


def get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def numbers_like(value):
    """A strategy of numbers related to ``value`` (negated, scaled far, off by one)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return st.sampled_from(EXTREMES)
    v = float(value)
    related = [-v, v * 1e300, v * 1e-300, v + 1, v - 1, -v - 1, v * 1000, 0.0, -abs(v) - 1e-9]
    return st.sampled_from([x for x in related if not math.isnan(x)] + [float("nan"), float("inf")])


@st.composite
def mutated(draw, doc, n_max=3):
    """``doc`` (deep-copied) with 1..n_max random mutations."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, n_max))):
        path = draw(st.sampled_from(list(all_paths(doc))))
        node = get(doc, path)
        parent, last = (get(doc, path[:-1]), path[-1]) if path else (None, None)
        op = draw(
            st.sampled_from(
                ["drop", "duplicate", "retype", "extreme", "related", "string", "resize", "nest", "add_key"]
            )
        )
        if op == "drop" and parent is not None:
            del parent[last]
        elif op == "duplicate" and parent is not None:
            if isinstance(parent, dict):
                parent[draw(st.one_of(KEYS, st.just(f"{last}_2")))] = copy.deepcopy(node)
            else:
                parent.insert(draw(st.integers(0, len(parent))), copy.deepcopy(node))
        elif op == "add_key" and isinstance(node, dict):
            node[draw(KEYS)] = draw(VALUES)
        elif op == "resize" and isinstance(node, list):
            if node and draw(st.booleans()):
                del node[draw(st.integers(0, len(node) - 1))]
            else:
                node.append(copy.deepcopy(node[-1]) if node and draw(st.booleans()) else draw(SCALARS))
        elif parent is not None:
            new = {
                "retype": VALUES,
                "extreme": st.sampled_from(EXTREMES),
                "related": numbers_like(node),
                "string": TEXT,
                "nest": st.sampled_from([{"value": node}, [node], [[node]], {}, []]),
                "resize": SCALARS,
                "add_key": VALUES,
                "drop": VALUES,
                "duplicate": VALUES,
            }[op]
            parent[last] = draw(new)
    return doc


# -- documents ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fuzz_root(tmp_path_factory):
    """A copy of scenes/ (with the hardening base scene and its support files) and sweeps/."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(h.REPO / "scenes", root / "scenes")
    shutil.copytree(h.REPO / "sweeps", root / "sweeps")
    h.write_support_files(root / "scenes")
    return root


def scene_documents() -> list[dict]:
    docs = [tomllib.loads(p.read_text(encoding="utf-8")) for p in SCENE_FILES]
    return docs + [h.base_scene(), h.base_scene("thinlens", envmap=True), h.base_scene("orthographic")]


SCENE_DOCS = scene_documents()
SWEEP_DOCS = [tomllib.loads(p.read_text(encoding="utf-8")) for p in SWEEP_FILES]


@contextlib.contextmanager
def time_limit(seconds):
    """Fail an example that runs longer than ``seconds`` (a hang is a finding too)."""

    def alarm(signum, frame):
        raise TimeoutError(f"example ran longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def check_refusal(err: UserError, root: Path):
    msg = str(err)
    assert msg.strip() and "\n" not in msg and "Traceback" not in msg, repr(msg)
    assert str(root) in msg or msg.startswith("--set"), f"the message names no file: {msg!r}"


def numbers_in(node):
    """Every float in nested dicts / lists / tuples."""
    if isinstance(node, float):
        yield node
    elif isinstance(node, dict):
        for v in node.values():
            yield from numbers_in(v)
    elif isinstance(node, (list, tuple)):
        for v in node:
            yield from numbers_in(v)


def check_accepted(scene):
    """An accepted scene makes sense: finite camera matrices, a rotation, positive image size."""
    cam = scene.camera
    matrices = (
        ("rotation", "translation", "centre")
        if cam.is_equirectangular
        else ("K", "rotation", "translation", "P", "centre")
    )
    for name in matrices:  # the equirectangular camera has no K and no P: its window instead
        value = np.asarray(getattr(cam, name), dtype=np.float64)
        assert np.all(np.isfinite(value)), f"camera.{name} is not finite: {value}"
    if cam.is_equirectangular:
        for lo, hi in cam.sphere_window:
            assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, cam.sphere_window
    for name in (
        "focal_length_m",
        "f_number",
        "aperture_diameter_m",
        "focus_distance_m",
        "sensor_distance_m",
        "reference_depth_m",
    ):
        value = getattr(cam, name)
        assert value is None or (math.isfinite(value) and value > 0), f"camera.{name} = {value!r}"
    assert np.allclose(cam.rotation @ cam.rotation.T, np.eye(3), atol=1e-6), cam.rotation
    assert cam.width >= 1 and cam.height >= 1
    for where, values in (("objects", scene.objects), ("lights", scene.lights)):
        bad = [x for x in numbers_in(values) if not math.isfinite(x)]
        assert not bad, f"{where} hold non-finite values: {bad}"
    if scene.sensor is not None:
        bad = {k: v for k, v in vars(scene.sensor).items() if isinstance(v, float) and not math.isfinite(v)}
        assert not bad, f"sensor: {bad}"
    if scene.lens is not None and cam.model in ("pinhole", "thinlens"):
        try:
            scene.lens.validate_for_camera(cam.K, (cam.width, cam.height), scene.source)
        except ConfigError:
            pass


def write_mutant(root: Path, doc: dict, name="mutant.toml", folder="scenes") -> Path:
    path = root / folder / name
    path.write_text(h.dumps(doc), encoding="utf-8")
    return path


def load_or_refuse(path: Path, root: Path):
    """The scene, or None when it is refused as it should be (UserError of one line)."""
    try:
        with time_limit(EXAMPLE_TIMEOUT_S):
            scene = scene_mod.load(path)
    except UserError as err:
        check_refusal(err, root)
        event("refused")
        return None
    check_accepted(scene)
    event("accepted")
    return scene


# -- the properties ---------------------------------------------------------------------------------
@settings(max_examples=LOAD_EXAMPLES, **FUZZ)
@given(data=st.data())
def test_mutated_scene_loads_or_is_refused(fuzz_root, data):
    doc = data.draw(st.sampled_from(SCENE_DOCS).flatmap(mutated), label="document")
    load_or_refuse(write_mutant(fuzz_root, doc), fuzz_root)


SET_TEXT = st.one_of(
    TEXT,
    VALUES.map(lambda v: h.dumps({"v": v})[4:].strip()),
    st.sampled_from(["nan", "inf", "-1", "0", "1e300", "[1, 2]", "1,2,3", "{a = 1}", "true", "[[1]]", "", "=", '""']),
)


@st.composite
def set_items(draw, doc):
    """``--set KEY=VALUE`` items: keys are positions in ``doc`` (``objects.0.radius``) or random."""
    random_key = st.one_of(
        KEYS.filter(bool), st.lists(st.one_of(KEYS, st.integers(0, 9).map(str)), min_size=1, max_size=4).map(".".join)
    )
    items = []
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from([p for p in all_paths(doc) if p and isinstance(p[-1], str)]))
        if draw(st.integers(0, 4)) == 0:
            items.append(f"{draw(random_key)}={draw(SET_TEXT)}")
            continue
        same = get(doc, path)
        value = draw(
            st.one_of(st.just(same), numbers_like(same), SET_TEXT, VALUES).map(
                lambda v: v if isinstance(v, str) else h.dumps({"v": v})[4:].strip()
            )
        )
        items.append(".".join(str(p) for p in path) + f"={value}")
    return items


@settings(max_examples=SET_EXAMPLES, **FUZZ)
@given(data=st.data())
def test_set_overrides_apply_or_are_refused(fuzz_root, data):
    """``--set`` on any key of a (possibly mutated) scene: loaded, or a one-line UserError."""
    doc = data.draw(st.sampled_from(SCENE_DOCS), label="document")
    if data.draw(st.booleans(), label="mutate the file too"):
        doc = data.draw(mutated(doc, n_max=1), label="mutated")
    items = data.draw(set_items(doc), label="--set")
    path = write_mutant(fuzz_root, doc)
    try:
        with time_limit(EXAMPLE_TIMEOUT_S):
            scene = scene_mod.load(path, overrides=items)
    except UserError as err:
        check_refusal(err, fuzz_root)
        event("refused")
        return
    event("accepted")
    check_accepted(scene)


@settings(max_examples=RENDER_EXAMPLES, **FUZZ)
@given(data=st.data())
def test_mutated_scene_renders_or_is_refused(fuzz_root, data):
    """Accepted mutants render through the CLI at 16×12 px, 1 spp; nothing is written outside -o."""
    doc = data.draw(st.sampled_from(SCENE_DOCS).flatmap(lambda d: mutated(d, n_max=1)), label="document")
    if isinstance(doc.get("render"), dict):
        doc["render"]["spp"] = 1
    if isinstance(doc.get("camera"), dict):
        doc["camera"]["resolution"] = [16, 12]
    path = write_mutant(fuzz_root, doc)
    assume(load_or_refuse(path, fuzz_root) is not None)
    work, out = fuzz_root / "work", fuzz_root / "out"
    for folder in (work, out):
        shutil.rmtree(folder, ignore_errors=True)
    work.mkdir()
    before = h.tree(fuzz_root)
    err = io.StringIO()
    cwd = os.getcwd()
    os.chdir(work)
    try:
        with time_limit(EXAMPLE_TIMEOUT_S), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["render", str(path), "-o", str(out)])
    finally:
        os.chdir(cwd)
    after = {k: v for k, v in h.tree(fuzz_root).items() if not k.startswith("out")}
    assert before == after, f"files written outside -o: {sorted(set(after) ^ set(before))}"
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert "Traceback" not in err.getvalue()
    event(f"render exit {rc}")
    if rc == 0:
        assert any(p.suffix == ".json" for p in out.iterdir())
    else:
        assert rc == 2 and len(lines) == 1, (rc, err.getvalue())
        assert not out.exists() or not any(out.iterdir())


@settings(max_examples=SWEEP_EXAMPLES, **FUZZ)
@given(data=st.data())
def test_mutated_sweep_dry_run_lists_or_is_refused(fuzz_root, data):
    """``lenssim batch SWEEP --dry-run`` on a mutated sweep: exit 0 (frames listed, invalid
    frames marked) or exit 2 with one line; no traceback, no hang, no file written."""
    doc = data.draw(st.sampled_from(SWEEP_DOCS).flatmap(mutated), label="sweep")
    path = write_mutant(fuzz_root, doc, "mutant_sweep.toml", "sweeps")
    before = h.tree(fuzz_root)
    err = io.StringIO()
    with time_limit(EXAMPLE_TIMEOUT_S), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["batch", str(path), "--dry-run"])
    assert h.tree(fuzz_root) == before
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert "Traceback" not in err.getvalue()
    event(f"dry-run exit {rc}")
    assert rc == 0 or (rc == 2 and len(lines) == 1), (rc, err.getvalue())


@pytest.mark.parametrize(
    "axis",
    [
        {
            "kind": "random",
            "count": 10**12,
            "seed": 1,
            "values": {"camera.fx_px": {"dist": "normal", "mean": 820.0, "std": 20.0}},
        },
        {"kind": "grid", "values": {f"objects.0.{k}": list(range(200)) for k in ("position", "scale", "rotation_deg")}},
    ],
    ids=["random-count-1e12", "grid-8e6"],
)
def test_huge_sweep_is_refused_before_it_is_expanded(fuzz_root, capsys, axis):
    """Found by the long fuzz run: count = 1e12 tried to allocate 7 TiB (MemoryError traceback)."""
    doc = {"scene": "../scenes/checkerboard.toml", "axes": [axis]}
    path = write_mutant(fuzz_root, doc, "huge_sweep.toml", "sweeps")
    with time_limit(EXAMPLE_TIMEOUT_S):
        assert main(["batch", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "axes.0." in err and "at most 1000000" in err, err


def test_mutations_reach_every_kind_of_change():
    """The mutator is no no-op: from one small document a single mutation reaches each kind of
    change the module docstring promises (hypothesis.find raises when none of 5000 draws does)."""
    from hypothesis import find

    tiny = {"t": {"x": 1.5, "v": [1, 2, 3]}}
    cfg = settings(database=None, derandomize=True, max_examples=5000)

    def x_is(cond):
        return lambda d: isinstance(d.get("t"), dict) and "v" in d["t"] and cond(d["t"].get("x", "<dropped>"))

    changes = {
        "dropped": x_is(lambda x: x == "<dropped>"),
        "negative": x_is(lambda x: isinstance(x, float) and x < 0),
        "nan": x_is(lambda x: isinstance(x, float) and math.isnan(x)),
        "inf": x_is(lambda x: isinstance(x, float) and math.isinf(x)),
        "huge": x_is(lambda x: isinstance(x, float) and 1e300 <= abs(x) < math.inf),
        "retyped": x_is(lambda x: isinstance(x, bool)),
        "non-ASCII": x_is(lambda x: isinstance(x, str) and not x.isascii()),
        "long string": x_is(lambda x: isinstance(x, str) and len(x) >= 200),
        "nested": x_is(lambda x: isinstance(x, dict) and x.get("value") == 1.5),
        "new key": lambda d: isinstance(d.get("t"), dict) and len(d["t"]) == 3,
        "duplicated": lambda d: isinstance(d.get("t"), dict) and list(d["t"].values()).count(1.5) == 2,
        "list length": lambda d: (
            isinstance(d.get("t"), dict) and isinstance(d["t"].get("v"), list) and len(d["t"]["v"]) != 3
        ),
    }
    for name, cond in changes.items():
        assert cond(find(mutated(tiny, n_max=1), cond, settings=cfg)), name
