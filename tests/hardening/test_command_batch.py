"""Malformed input to ``lenssim batch``: sweep file keys (scene, name pattern, seeds, [set],
[[axes]] of each kind), engine flags, --workers, --resume misuse and --set. Exit 2, one line
naming the sweep file and key (``set.<key>``, ``axes.<i>...``) or the flag, nothing written."""

import json

import pytest
from cmd_helpers import SWEEP, assert_refused, case, replaced

B = "batch p/sweep.toml -o out"
GRID = '[[axes]]\nkind = "grid"\n[axes.values]\n"camera.position" = [[0, 0, -2], [0, 0, -3]]\n'


def sweep(old, new):
    return {"sweep.toml": replaced(SWEEP, old, new)}


def axes(text):
    """The sweep with its [[axes]] replaced by ``text``."""
    return {"sweep.toml": replaced(SWEEP, GRID, text)}


def existing_batch(sha="0" * 64):
    """A batch folder ``p/out`` as an earlier run leaves it (manifest and batch.json)."""
    return {"out/manifest.jsonl": "", "out/batch.json": json.dumps({"sweep_sha256": sha})}


CASES = [
    case("no-sweep", "batch", "lenssim batch", "sweep"),
    case("missing-sweep", "batch p/none.toml -o out", "none.toml", "not found"),
    case("malformed-toml", B, "sweep.toml:", "malformed TOML", files={"sweep.toml": SWEEP + "[set\n"}),
    case("binary-sweep", "batch p/binary.toml -o out", "binary.toml"),
    case("unknown-top-key", B, "sweep.toml", "axis", files={"sweep.toml": "axis = 1\n" + SWEEP}),
    case("scene-missing-key", B, "sweep.toml", "scene", files=sweep('scene = "scene.toml"\n', "")),
    case(
        "scene-not-found",
        B,
        "sweep.toml",
        "scene",
        "nothere.toml",
        files=sweep('scene = "scene.toml"', 'scene = "nothere.toml"'),
    ),
    case("scene-invalid", B, "scene.toml", "camera.resolution", files={"scene.toml": "[camera]\nresolution = 3\n"}),
    case("name-not-a-string", B, "sweep.toml", "name", files=sweep('name = "f_{index:03d}"', "name = 3")),
    case(
        "name-unknown-field",
        B,
        "sweep.toml",
        "name",
        "{focus}",
        files=sweep('name = "f_{index:03d}"', 'name = "f_{focus}"'),
    ),
    case("name-bad-template", B, "sweep.toml", "name", files=sweep('name = "f_{index:03d}"', 'name = "f_{index"')),
    case(
        "name-same-for-all", B, "sweep.toml", "name", "both named", files=sweep('name = "f_{index:03d}"', 'name = "f"')
    ),
    case("name-leaves-folder", B, "sweep.toml", "name", files=sweep('name = "f_{index:03d}"', 'name = "../f_{index}"')),
    case("seeds-bad", B, "sweep.toml", "seeds", files={"sweep.toml": 'seeds = "random"\n' + SWEEP}),
    case("set-not-a-table", B, "sweep.toml", "set", files=sweep('[set]\n"render.spp" = 1', "set = 3")),
    case("set-bad-value", B, "sweep.toml", "set.render.spp", files=sweep('"render.spp" = 1', '"render.spp" = "many"')),
    case("set-out-of-range", B, "sweep.toml", "set.render.spp", files=sweep('"render.spp" = 1', '"render.spp" = 0')),
    case("set-unknown-key", B, "sweep.toml", "set.camra", files=sweep('"render.spp" = 1', '"camra.x" = 1')),
    case(
        "set-free-form-bad",
        B,
        "sweep.toml",
        "set.lens.distortion.k1",
        files=sweep('"render.spp" = 1', '"lens.distortion.k1" = "abc"'),
    ),
    case(
        "set-cross-field", B, "sweep.toml", "set.camera.fy_px", files=sweep('"render.spp" = 1', '"camera.fy_px" = 30.0')
    ),
    case(
        "axes-not-tables",
        B,
        "sweep.toml: axes:",
        "[[axes]]",
        files={"sweep.toml": "axes = 3\n" + replaced(SWEEP, GRID, "")},
    ),
    case("axis-kind-bad", B, "sweep.toml", "axes.0.kind", files=axes('[[axes]]\nkind = "cube"\n')),
    case(
        "axis-unknown-key",
        B,
        "sweep.toml",
        "axes.0.count",
        files=axes(GRID.replace('kind = "grid"', 'kind = "grid"\ncount = 3')),
    ),
    case("axis-no-values", B, "sweep.toml", "axes.0.values", files=axes('[[axes]]\nkind = "grid"\n')),
    case(
        "grid-values-not-a-list",
        B,
        "sweep.toml",
        "axes.0.values.camera.f_number",
        files=axes('[[axes]]\nkind = "grid"\n[axes.values]\n"camera.f_number" = 2.8\n'),
    ),
    case(
        "grid-values-empty",
        B,
        "sweep.toml",
        "axes.0.values.camera.f_number",
        files=axes('[[axes]]\nkind = "grid"\n[axes.values]\n"camera.f_number" = []\n'),
    ),
    case(
        "zip-lengths-differ",
        B,
        "sweep.toml",
        "axes.0.values",
        "same length",
        files=axes('[[axes]]\nkind = "zip"\n[axes.values]\n"camera.f_number" = [2.8, 4.0]\n"render.spp" = [1]\n'),
    ),
    case(
        "random-count-zero",
        B,
        "sweep.toml",
        "axes.0.count",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 0\nseed = 1\n[axes.values]\n'
            '"camera.f_number" = { dist = "uniform", low = 2.0, high = 4.0 }\n'
        ),
    ),
    case(
        "random-seed-negative",
        B,
        "sweep.toml",
        "axes.0.seed",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 2\nseed = -1\n[axes.values]\n'
            '"camera.f_number" = { dist = "uniform", low = 2.0, high = 4.0 }\n'
        ),
    ),
    case(
        "random-dist-bad",
        B,
        "sweep.toml",
        "axes.0.values.camera.f_number.dist",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            '"camera.f_number" = { dist = "poisson", low = 2.0, high = 4.0 }\n'
        ),
    ),
    case(
        "random-uniform-high-below-low",
        B,
        "sweep.toml",
        "axes.0.values.camera.f_number.high",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            '"camera.f_number" = { dist = "uniform", low = 4.0, high = 2.0 }\n'
        ),
    ),
    case(
        "random-normal-std-negative",
        B,
        "sweep.toml",
        "axes.0.values.camera.f_number.std",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            '"camera.f_number" = { dist = "normal", mean = 4.0, std = -1.0 }\n'
        ),
    ),
    case(
        "random-choice-empty",
        B,
        "sweep.toml",
        "axes.0.values.render.spp.values",
        files=axes(
            '[[axes]]\nkind = "random"\ncount = 2\nseed = 1\n[axes.values]\n'
            '"render.spp" = { dist = "choice", values = [] }\n'
        ),
    ),
    case(
        "axis-key-unknown",
        B,
        "sweep.toml",
        "axes",
        "camera.f_numbr",
        files=axes('[[axes]]\nkind = "grid"\n[axes.values]\n"camera.f_numbr" = [2.8, 4.0]\n'),
    ),
    case("axis-key-twice", B, "sweep.toml", "axes.1.values.camera.position", files=axes(GRID + GRID)),
    # flags
    case("workers-zero", B + " --workers 0", "--workers"),
    case("workers-negative", B + " --workers -1", "--workers"),
    case("workers-huge", B + " --workers 100000", "--workers"),
    case("workers-not-int", B + " --workers two", "--workers"),
    case("chunk-zero", B + " --chunk 0", "--chunk"),
    case("engine-choice", B + " --engine threads", "--engine"),
    case("engine-inline-with-workers", B + " --engine inline --workers 2", "--workers", "inline"),
    case("scheduler-with-local-engine", B + " --engine processes --scheduler tcp://127.0.0.1:1", "--scheduler"),
    case("log-interval-zero", B + " --log-interval-s 0", "--log-interval-s"),
    case("log-interval-nan", B + " --log-interval-s nan", "--log-interval-s"),
    case("old-log-interval-flag", B + " --log-interval 5", "unrecognized arguments: --log-interval 5"),
    case("progress-choice", B + " --progress loud", "--progress"),
    case("resume-with-dry-run", B + " --resume --dry-run", "--resume", "--dry-run"),
    case(
        "resume-changed-sweep", "batch p/sweep.toml -o p/out --resume", "sweep.toml", "changed", files=existing_batch()
    ),
    case("existing-batch-without-resume", "batch p/sweep.toml -o p/out", "out", "--resume", files=existing_batch()),
    case("set-without-equals", B + " --set render.spp", "--set", "render.spp"),
    case("set-unknown-key", B + " --set camera.f_numbr=2", "--set", "camera.f_numbr"),
    case("set-bad-type", B + " --set render.spp=many", "--set", "render.spp"),
    case("set-bad-toml", B + " --set camera.look_at=[0,0", "--set", "camera.look_at"),
    case("set-key-the-axes-vary", B + " --set camera.position=[0,0,-4]", "--set", "camera.position", "axes"),
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_batch_refuses(tmp_path, capsys, monkeypatch, c):
    assert_refused(tmp_path, capsys, monkeypatch, c)
