"""Hostile input to the keys, files and commands of the last round: lens prescriptions
(``camera.lens_file``, ``lenssim lens``), ``[camera.motion]`` with its keyframes and trajectory
CSVs, ``[camera.shutter]``, ``lenssim sequence`` and ``[lens.diffraction]``.

Every numeric key gets NaN, ±inf, a wrong type, zero, a negative and a huge value — those of
them outside the key's schema range (a value the schema allows is not a fault); every file key
a missing file, a folder, a FIFO, a symlink to /dev/zero, a file over the size cap, a binary
file, an empty and a truncated one. Each case must be refused as the scene keys are
(:func:`cmd_helpers.assert_refused`): exit 2, one stderr line naming the file and the key or
flag, no traceback, nothing written.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from cmd_helpers import BINARY, REPO, assert_refused, case
from scene_helpers import dumps, set_key

from lenssim.base.inputfile import MAX_TEXT_BYTES
from lenssim.diffraction.config import AIRY_FIELDS, FRESNEL_FIELDS, PUPIL_FIELDS
from lenssim.lenssystem.readers._text import MAX_LENS_BYTES
from lenssim.motion.config import KEYFRAME_FIELDS, MOTION_FIELDS, SHUTTER_FIELDS

#: A warning would reach the CLI's stderr as a second line (numpy's overflow in a norm did).
pytestmark = pytest.mark.filterwarnings("error")

#: Hostile numbers by name; :func:`outside` keeps those a key's schema refuses.
NUMBERS = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf, "zero": 0.0, "negative": -1.0, "huge": 1e300}
#: Special files made under ``tmp_path/special`` before each case (named by absolute path).
SPECIALS = ("fifo", "dev-zero", "over-cap")

CAMERA = {"resolution": [16, 12], "position": [0.0, 0.0, -2.0], "look_at": [0.0, 0.0, 0.0]}
WORLD = {"objects": [{"type": "sphere", "radius": 0.5}], "lights": [{"type": "constant"}]}
TRAJECTORY = "t,px,py,pz,qw,qx,qy,qz\n0.0,0,0,-2,1,0,0,0\n0.05,0.01,0,-2,1,0,0,0\n0.1,0.02,0,-2,1,0,0,0\n"
KEYFRAMES = [
    {"time_s": 0.0, "position": [0.0, 0.0, -2.0], "look_at": [0.0, 0.0, 0.0]},
    {"time_s": 0.1, "position": [0.1, 0.0, -2.0], "look_at": [0.0, 0.0, 0.0]},
]


def scene(camera: dict, lens: dict | None = None) -> dict:
    doc = {"render": {"spp": 1, "seed": 0}, "camera": {**CAMERA, **camera}, **WORLD}
    if lens is not None:
        doc["lens"] = lens
    return doc


PINHOLE = {"model": "pinhole", "focal_length_mm": 35.0, "sensor_width_mm": 36.0}
ROLLING = {"type": "rolling", "exposure_ms": 2.0, "line_delay_us": 100.0}
BASES = {
    "velocity.toml": scene(
        {
            **PINHOLE,
            "shutter": ROLLING,
            "motion": {"linear_velocity_m_s": [0.1, 0.0, 0.0], "angular_velocity_deg_s": [0.0, 30.0, 0.0]},
        }
    ),
    "file.toml": scene({**PINHOLE, "shutter": {"type": "global", "exposure_ms": 2.0}, "motion": {"file": "traj.csv"}}),
    "keys.toml": scene(
        {**PINHOLE, "shutter": {"type": "global", "exposure_ms": 2.0}, "motion": {"keyframes": KEYFRAMES}}
    ),
    "lens.toml": scene(
        {
            "model": "lens",
            "lens_file": "triplet.toml",
            "sensor_width_mm": 36.0,
            "f_number": 8.0,
            "focus_distance_m": 2.0,
        }
    ),
    "airy.toml": scene(
        {"model": "thinlens", "focal_length_mm": 50.0, "pixel_pitch_um": 2.0, "f_number": 8.0, "focus_distance_m": 2.0},
        {"diffraction": {"model": "airy"}},
    ),
    "pupil.toml": scene(
        {
            "model": "lens",
            "lens_file": "triplet.toml",
            "sensor_width_mm": 36.0,
            "f_number": 8.0,
            "focus_distance_m": 2.0,
        },
        {"diffraction": {"model": "pupil"}},
    ),
    "fresnel.toml": scene(
        {"model": "pinhole", "focal_length_mm": 50.0, "pixel_pitch_um": 20.0, "pinhole_diameter_mm": 0.2},
        {"diffraction": {"model": "fresnel"}},
    ),
}
TRIPLET = (REPO / "lenses" / "cooke-triplet.toml").read_text()
SUPPORT = {"traj.csv": TRAJECTORY, "triplet.toml": TRIPLET}


def inside(field, value: float) -> bool:
    """Whether the schema ``field`` allows the number ``value``."""
    if not math.isfinite(value):
        return False
    if field.min is not None and (value < field.min or (field.min_exclusive and value == field.min)):
        return False
    return field.max is None or value <= field.max


def outside(field) -> dict:
    """The :data:`NUMBERS` the schema ``field`` refuses."""
    return {name: v for name, v in NUMBERS.items() if not inside(field, v)}


def edited(base: str, key: str, value) -> dict:
    """The files of a case: the support files and base scene ``base`` with ``key`` set to ``value``."""
    import copy

    doc = set_key(copy.deepcopy(BASES[base]), key, value)
    return {**SUPPORT, base: dumps(doc)}


def render(base: str) -> str:
    return f"render p/{base} -o p/out"


def key_cases(base: str, prefix: str, fields: dict, skip=()) -> list:
    """One case per refused hostile value of each numeric key and a wrong type of every key."""
    out = []
    for name, field in fields.items():
        if name in skip or field.kind in ("table_list", "mat3"):
            continue
        key = prefix + name
        wrong = 3 if field.kind == "str" else "yes" if field.kind == "bool" else "x"
        out.append(case(f"{base}:{name}:wrong-type", render(base), base, key, files=edited(base, key, wrong)))
        if field.kind in ("float", "int"):
            numbers = outside(field)
            values = {n: (int(v) if field.kind == "int" and math.isfinite(v) else v) for n, v in numbers.items()}
        elif field.kind in ("vec3", "ivec2"):
            length = 3 if field.kind == "vec3" else 2
            values = {n: [v] + [1.0] * (length - 1) for n, v in outside(field).items()}
            values["short"] = [1.0] * (length - 1)
        else:
            values = {}
        for n, v in values.items():
            out.append(case(f"{base}:{name}:{n}", render(base), base, key, files=edited(base, key, v)))
    return out


SCENE_KEYS = (
    key_cases("velocity.toml", "camera.shutter.", SHUTTER_FIELDS, skip=("readout_ms",))
    + key_cases(
        "velocity.toml", "camera.motion.", MOTION_FIELDS, skip=("keyframes", "file", "interpolation", "hold_ends")
    )
    + key_cases("file.toml", "camera.motion.", {k: MOTION_FIELDS[k] for k in ("file", "interpolation", "hold_ends")})
    + key_cases("keys.toml", "camera.motion.keyframes.0.", KEYFRAME_FIELDS, skip=("up", "rotation", "translation"))
    + key_cases("airy.toml", "lens.diffraction.", AIRY_FIELDS)
    + key_cases("pupil.toml", "lens.diffraction.", {k: PUPIL_FIELDS[k] for k in ("tiles", "pupil_grid")})
    + key_cases("fresnel.toml", "lens.diffraction.", {"object_distance_m": FRESNEL_FIELDS["object_distance_m"]})
)
# the keyframes' messages name the list item as keyframes[0]
SCENE_KEYS = [
    c
    if "keyframes.0." not in c.where[1]
    else case(c.id, list(c.argv), c.where[0], c.where[1].replace("keyframes.0.", "keyframes[0]."), files=dict(c.files))
    for c in SCENE_KEYS
]

LENS_CAMERA_KEYS = [
    case(
        f"lens:{key}:{n}",
        render("lens.toml"),
        "lens.toml",
        f"camera.{key}",
        files=edited("lens.toml", f"camera.{key}", v),
    )
    for key, values in {
        "focus_distance_m": {**NUMBERS, "wrong-type": "x"},
        "f_number": {**NUMBERS, "wrong-type": "x"},
        "wavelengths_nm": {n: [v, 550.0, 465.0] for n, v in NUMBERS.items()},
    }.items()
    for n, v in values.items()
]


def file_cases(base: str, key: str, name: str, valid: str) -> list:
    """A missing file, a folder, an empty, truncated and binary file, and the :data:`SPECIALS`,
    for the file key ``key`` of ``base`` (a file named like ``name``, whose valid text is
    ``valid``); the special files are given by absolute path (``{special}``, see the test)."""
    stem, suffix = name.rsplit(".", 1)
    out = [
        case(f"{base}:{key}:missing", render(base), base, key, files=edited(base, key, f"none.{suffix}")),
        case(
            f"{base}:{key}:folder",
            render(base),
            base,
            key,
            files={**edited(base, key, f"dir.{suffix}"), f"dir.{suffix}/x": ""},
        ),
        case(f"{base}:{key}:wrong-type", render(base), base, key, files=edited(base, key, 7)),
        case(
            f"{base}:{key}:empty",
            render(base),
            f"bad.{suffix}",
            files={**edited(base, key, f"bad.{suffix}"), f"bad.{suffix}": ""},
        ),
        case(
            f"{base}:{key}:truncated",
            render(base),
            f"bad.{suffix}",
            files={**edited(base, key, f"bad.{suffix}"), f"bad.{suffix}": valid[: len(valid) // 2]},
        ),
        case(
            f"{base}:{key}:binary",
            render(base),
            f"bad.{suffix}",
            files={**edited(base, key, f"bad.{suffix}"), f"bad.{suffix}": BINARY},
        ),
    ]
    for special in SPECIALS:
        out.append(
            case(
                f"{base}:{key}:{special}",
                render(base),
                f"{special}.{suffix}",
                files=edited(base, key, f"{{special}}/{special}.{suffix}"),
            )
        )
    return out


FILE_KEYS = file_cases("file.toml", "camera.motion.file", "traj.csv", TRAJECTORY) + file_cases(
    "lens.toml", "camera.lens_file", "triplet.toml", TRIPLET
)

#: Trajectory CSV rows with one bad value each (the row of t = 0.05 s is replaced).
ROW = "0.05,0.01,0,-2,1,0,0,0"
CSV_ROWS = [
    case(
        f"csv:{n}",
        render("file.toml"),
        "traj.csv",
        files={**edited("file.toml", "camera.motion.file", "traj.csv"), "traj.csv": TRAJECTORY.replace(ROW, row)},
    )
    for n, row in {
        "t-nan": "nan,0.01,0,-2,1,0,0,0",
        "t-inf": "inf,0.01,0,-2,1,0,0,0",
        "t-huge": "1e300,0.01,0,-2,1,0,0,0",
        "t-backwards": "-1,0.01,0,-2,1,0,0,0",
        "t-repeated": "0.0,0.01,0,-2,1,0,0,0",
        "p-nan": "0.05,nan,0,-2,1,0,0,0",
        "p-inf": "0.05,0.01,-inf,-2,1,0,0,0",
        "p-huge": "0.05,1e300,0,-2,1,0,0,0",
        "q-zero": "0.05,0.01,0,-2,0,0,0,0",
        "q-nan": "0.05,0.01,0,-2,nan,0,0,0",
        "q-huge": "0.05,0.01,0,-2,1e300,1e300,0,0",
        "short-row": "0.05,0.01,0",
        "long-row": ROW + ",1",
        "word": "0.05,x,0,-2,1,0,0,0",
    }.items()
] + [
    case(
        "csv:t-huge-last",
        render("file.toml"),
        "traj.csv",
        "t",
        files={
            **edited("file.toml", "camera.motion.file", "traj.csv"),
            "traj.csv": TRAJECTORY.replace("0.1,0.02", "1e300,0.02"),
        },
    )
]

SEQUENCE = "sequence p/velocity.toml --format none -o p/seq"
SEQUENCE_FLAGS = [
    case(
        f"sequence:{flag}:{n}",
        f"{SEQUENCE} {flag} {v} {other}",
        flag,
        files=SUPPORT | {"velocity.toml": dumps(BASES["velocity.toml"])},
    )
    for flag, other in (("--fps", "--duration 0.1"), ("--duration", "--fps 10"))
    for n, v in {
        "nan": "nan",
        "inf": "inf",
        "-inf": "-inf",
        "zero": "0",
        "negative": "-1",
        "huge": "1e300",
        "word": "x",
    }.items()
]

LENS_INFO = "lens info p/triplet.toml"
LENS_FLAGS = [
    case(f"lens-info:{flag}:{n}", f"{LENS_INFO} {flag} {v}", flag, files=SUPPORT)
    for flag, values in {
        "--focus-m": ("nan", "-inf", "0", "-1", "1e300", "x"),
        "--f-number": ("nan", "inf", "-inf", "0", "-1", "1e300", "x"),
        "--field-deg": ("nan", "inf", "-inf", "0", "-1", "1e300", "x"),
        "--wavelength-nm": ("nan", "inf", "-inf", "0", "-1", "1e300", "x", "550,nan,465"),
    }.items()
    for n, v in zip(values, values, strict=True)
]
LENS_INFO_FILES = [
    case("lens-info:missing", "lens info p/none.toml", "none.toml"),
    case("lens-info:folder", "lens info p/dir.toml", "dir.toml", files={"dir.toml/x": ""}),
    case("lens-info:empty", "lens info p/bad.toml", "bad.toml", files={"bad.toml": ""}),
    case("lens-info:truncated", "lens info p/bad.toml", "bad.toml", files={"bad.toml": TRIPLET[: len(TRIPLET) // 2]}),
    case("lens-info:binary-dat", "lens info p/bad.dat", "bad.dat", files={"bad.dat": BINARY}),
    case("lens-info:binary-zmx", "lens info p/bad.zmx", "bad.zmx", files={"bad.zmx": BINARY}),
    *(case(f"lens-info:{s}", f"lens info {{special}}/{s}.toml", f"{s}.toml") for s in SPECIALS),
]

CASES = SCENE_KEYS + LENS_CAMERA_KEYS + FILE_KEYS + CSV_ROWS + SEQUENCE_FLAGS + LENS_FLAGS + LENS_INFO_FILES


def make_specials(folder: Path) -> None:
    """A FIFO, a symlink to /dev/zero and a sparse file over both size caps, for each suffix."""
    folder.mkdir()
    over = max(MAX_TEXT_BYTES, MAX_LENS_BYTES) + 1
    for suffix in ("csv", "toml"):
        os.mkfifo(folder / f"fifo.{suffix}")
        (folder / f"dev-zero.{suffix}").symlink_to("/dev/zero")
        with open(folder / f"over-cap.{suffix}", "wb") as fh:
            fh.truncate(over)


def with_specials(c, folder: Path):
    """``c`` with ``{special}`` in its arguments and files replaced by ``folder``."""
    import dataclasses

    def fill(x):
        return x.replace("{special}", str(folder)) if isinstance(x, str) else x

    return dataclasses.replace(
        c, argv=tuple(fill(a) for a in c.argv), files=tuple((name, fill(text)) for name, text in c.files)
    )


@pytest.mark.parametrize("c", CASES, ids=str)
def test_hostile_input_is_refused_in_one_line(tmp_path, capsys, monkeypatch, c):
    special = tmp_path / "special"
    make_specials(special)
    assert_refused(tmp_path, capsys, monkeypatch, with_specials(c, special))


def test_the_bases_are_valid(tmp_path):
    """Each base scene loads as it is (so a refusal above is the edited key's)."""
    from lenssim import scene as scene_mod

    for name, text in SUPPORT.items():
        (tmp_path / name).write_text(text)
    for name, doc in BASES.items():
        (tmp_path / name).write_text(dumps(doc))
        scene_mod.load(tmp_path / name)


def test_the_corpus_is_large_and_its_ids_distinct():
    assert len(CASES) > 200
    assert len({c.id for c in CASES}) == len(CASES)
