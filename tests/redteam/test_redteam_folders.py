"""Red-team corpus, folders lenssim reads back: a batch folder for ``--resume`` (manifest.jsonl,
batch.json), a photon-transfer folder for ``sensor analyze`` (ptc.json and its frames) and a
calibration dataset for ``calib verify`` (dataset.json and its images), each corrupted the way
a crash, a hand edit or a hostile sender would; and output folders holding links that point
outside. A corrupted index is refused (exit 2, one line naming the file and the key, nothing
changed), or, where lenssim documents that it renders such frames again, it does so without a
traceback and without touching anything outside the output folder."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from rt_helpers import Case, check_case, copy_of, edit_json, make_project, params, put, run_main, snapshot

RESUME = ["batch", "{P}/sweep.toml", "-o", "{O}", "--resume", "--progress", "none"]
ANALYZE = ["sensor", "analyze", "{O}"]
VERIFY = ["calib", "verify", "{O}"]
DEEP = "[" * 3000 + "]" * 3000
BATCH_JSON = "{O}/batch.json"
PTC_JSON = "{O}/ptc.json"
DATASET = "{O}/dataset.json"


def link(rel, target):
    def edit(out: Path) -> None:
        p = out / rel
        if p.exists() or p.is_symlink():
            p.unlink()
        p.symlink_to(target if str(target).startswith("/") else out.parent / target)

    return edit


def fifo(rel):
    def edit(out: Path) -> None:
        p = out / rel
        if p.exists():
            p.unlink()
        os.mkfifo(p)

    return edit


def mkdir(rel):
    def edit(out: Path) -> None:
        p = out / rel
        if p.exists():
            p.unlink()
        p.mkdir()

    return edit


def level0(change):
    def f(d):
        change(d["levels"][0])
        return d

    return f


def cam0(change):
    def f(d):
        change(d["cameras"][0])
        return d

    return f


def view0(change):
    return cam0(lambda c: change(c["views"][0]))


def setkey(key, value):
    def f(d):
        d[key] = value
        return d

    return f


def delkey(key):
    def f(d):
        d.pop(key)
        return d

    return f


def B(id, names, edit, **kw):
    return Case(f"resume-{id}", RESUME, names, copy_of("batch", edit), **kw)


def A(id, names, edit, argv=ANALYZE, **kw):
    return Case(f"analyze-{id}", argv, names, copy_of("ptc", edit), **kw)


def V(id, names, edit, **kw):
    return Case(f"verify-{id}", VERIFY, names, copy_of("calib", edit), **kw)


CASES = [
    # -- batch --resume: batch.json and manifest.jsonl ----------------------------------------------
    B("batch-json-not-json", BATCH_JSON, put("batch.json", "{")),
    B("batch-json-binary", BATCH_JSON, put("batch.json", b"\xff\xfe\x00garbage")),
    B("batch-json-list", BATCH_JSON, put("batch.json", "[]")),
    B("batch-json-string", BATCH_JSON, put("batch.json", '"x"')),
    B("batch-json-deep", BATCH_JSON, put("batch.json", DEEP)),
    B("batch-json-empty", BATCH_JSON, put("batch.json", "")),
    B("batch-json-folder", BATCH_JSON, mkdir("batch.json")),
    B("batch-json-fifo", BATCH_JSON, fifo("batch.json"), process=True, timeout=30),
    B("batch-json-dev-zero", BATCH_JSON, link("batch.json", "/dev/zero"), process=True, timeout=30),
    B(
        "batch-json-other-sweep",
        ("{P}/sweep.toml", "changed"),
        edit_json("batch.json", setkey("sweep_sha256", "0" * 64)),
    ),
    B("batch-json-sha-int", (BATCH_JSON, "sweep_sha256"), edit_json("batch.json", setkey("sweep_sha256", 5))),
    B("manifest-link-outside", "{O}/manifest.jsonl", link("manifest.jsonl", "outside/victim.txt")),
    B("manifest-link-dangling", "{O}/manifest.jsonl", link("manifest.jsonl", "outside/nothing.jsonl")),
    B("manifest-folder", "{O}/manifest.jsonl", mkdir("manifest.jsonl")),
    B("manifest-fifo", "{O}/manifest.jsonl", fifo("manifest.jsonl"), process=True, timeout=30),
    B("batch-json-link-outside", BATCH_JSON, link("batch.json", "outside/victim.txt")),
    # -- sensor analyze: ptc.json -----------------------------------------------------------------------
    A("deep", PTC_JSON, put("ptc.json", DEEP)),
    A("width-zero", (PTC_JSON, "width"), edit_json("ptc.json", setkey("width", 0))),
    A("width-string", (PTC_JSON, "width"), edit_json("ptc.json", setkey("width", "8"))),
    A("width-huge", (PTC_JSON, "width"), edit_json("ptc.json", setkey("width", 10**9))),
    A("height-missing", (PTC_JSON, "height"), edit_json("ptc.json", delkey("height"))),
    A("cfa-int", (PTC_JSON, "cfa"), edit_json("ptc.json", setkey("cfa", 5))),
    A("cfa-unknown", (PTC_JSON, "cfa"), edit_json("ptc.json", setkey("cfa", "XYZW"))),
    A("levels-one", (PTC_JSON, "levels"), edit_json("ptc.json", lambda d: {**d, "levels": d["levels"][:1]})),
    A("level-not-table", (PTC_JSON, "levels[0]"), edit_json("ptc.json", lambda d: {**d, "levels": [1, 2, 3]})),
    A(
        "level-exposure-nan",
        (PTC_JSON, "levels[0].exposure_s"),
        edit_json("ptc.json", level0(lambda lv: lv.update(exposure_s=float("nan")))),
    ),
    A(
        "level-photons-negative",
        (PTC_JSON, "levels[0].photons_per_pixel"),
        edit_json("ptc.json", level0(lambda lv: lv.update(photons_per_pixel=-1))),
    ),
    A(
        "level-bright-string",
        (PTC_JSON, "levels[0].bright"),
        edit_json("ptc.json", level0(lambda lv: lv.update(bright="a.png"))),
    ),
    A(
        "level-dark-int",
        (PTC_JSON, "levels[0].dark[1]"),
        edit_json("ptc.json", level0(lambda lv: lv.update(dark=["level_000_dark_a.png", 7]))),
    ),
    A("spatial-missing", (PTC_JSON, "spatial"), edit_json("ptc.json", delkey("spatial"))),
    A("spatial-not-table", (PTC_JSON, "spatial"), edit_json("ptc.json", setkey("spatial", [1]))),
    A(
        "spatial-outside",
        (PTC_JSON, "spatial.bright[0]"),
        edit_json(
            "ptc.json",
            lambda d: {**d, "spatial": {**d["spatial"], "bright": ["../outside/victim.txt", "spatial_bright_001.png"]}},
        ),
    ),
    A(
        "spatial-empty",
        (PTC_JSON, "spatial.dark"),
        edit_json("ptc.json", lambda d: {**d, "spatial": {**d["spatial"], "dark": []}}),
    ),
    A("expected-garbage", (PTC_JSON, "expected"), edit_json("ptc.json", setkey("expected", {"qe": "high"}))),
    A("expected-list", (PTC_JSON, "expected"), edit_json("ptc.json", setkey("expected", [1, 2]))),
    A("frame-missing", "{O}/level_000_bright_a.png", lambda out: (out / "level_000_bright_a.png").unlink()),
    A("frame-garbage", "{O}/level_000_bright_a.png", put("level_000_bright_a.png", b"\x89PNG garbage")),
    A("frame-text", "{O}/level_000_dark_b.png", put("level_000_dark_b.png", "hello\n")),
    A("frame-folder", "{O}/level_000_bright_a.png", mkdir("level_000_bright_a.png")),
    A(
        "frame-wrong-size",
        "{O}/level_000_bright_a.png",
        lambda out: (out / "level_000_bright_a.png").write_bytes(__import__("rt_helpers").png_bytes(4, 4)),
    ),
    A(
        "frame-tiff-garbage",
        "{O}/x.tiff",
        lambda out: (
            put("x.tiff", b"II*\x00garbage")(out),
            edit_json("ptc.json", level0(lambda lv: lv.update(bright=["x.tiff", "level_000_bright_b.png"])))(out),
        ),
    ),
    A(
        "frame-tiff-missing",
        "{O}/y.tiff",
        edit_json("ptc.json", level0(lambda lv: lv.update(bright=["y.tiff", "level_000_bright_b.png"]))),
    ),
    A(
        "report-output-fifo",
        ("--report", "{O}/report.json"),
        fifo("report.json"),
        argv=[*ANALYZE, "--report", "{O}/report.json"],
    ),
    A("report-output-empty", "--report", None, argv=[*ANALYZE, "--report", ""]),
    A("report-output-folder", ("--report", "{O}"), None, argv=[*ANALYZE, "--report", "{O}"]),
    A("report-output-under-file", "{O}/ptc.json", None, argv=[*ANALYZE, "--report", "{O}/ptc.json/r.json"], code=1),
    A(
        "emva1288-no-descriptor",
        "{O}/emva1288.txt",
        lambda out: (out / "emva1288.txt").unlink(),
        argv=[*ANALYZE, "--emva1288"],
    ),
    # -- calib verify: dataset.json -------------------------------------------------------------------
    V("binary", DATASET, put("dataset.json", b"\x00\xff")),
    V("deep", DATASET, put("dataset.json", DEEP)),
    V("list", DATASET, put("dataset.json", "[]")),
    V("no-format", (DATASET, "format"), edit_json("dataset.json", delkey("format"))),
    V("cameras-missing", (DATASET, "cameras"), edit_json("dataset.json", delkey("cameras"))),
    V("cameras-empty", (DATASET, "cameras"), edit_json("dataset.json", setkey("cameras", []))),
    V("camera-int", (DATASET, "cameras[0]"), edit_json("dataset.json", setkey("cameras", [5]))),
    V("camera-no-k", (DATASET, "cameras[0].K"), edit_json("dataset.json", cam0(lambda c: c.pop("K")))),
    V("camera-k-string", (DATASET, "cameras[0].K"), edit_json("dataset.json", cam0(lambda c: c.update(K="eye")))),
    V(
        "camera-k-nan",
        (DATASET, "cameras[0].K"),
        edit_json("dataset.json", cam0(lambda c: c.update(K=[[float("nan")] * 3] * 3))),
    ),
    V("views-int", (DATASET, "cameras[0].views"), edit_json("dataset.json", cam0(lambda c: c.update(views=5)))),
    V("views-empty", (DATASET, "cameras[0].views"), edit_json("dataset.json", cam0(lambda c: c.update(views=[])))),
    V("view-int", (DATASET, "cameras[0].views"), edit_json("dataset.json", cam0(lambda c: c.update(views=[5])))),
    V(
        "image-absolute",
        (DATASET, "cameras[0].views[0].image"),
        edit_json("dataset.json", view0(lambda v: v.update(image="/etc/hostname"))),
    ),
    V(
        "image-missing",
        (DATASET, "cameras[0].views[0].image"),
        edit_json("dataset.json", view0(lambda v: v.update(image="images/9999.png"))),
    ),
    V("image-garbage", "{O}/images/0000.png", put("images/0000.png", b"\x89PNG\r\n\x1a\ngarbage")),
    V("image-folder", (DATASET, "cameras[0].views[0].image"), mkdir("images/0000.png")),
    V("image-link-outside", (DATASET, "cameras[0].views[0].image"), link("images/0000.png", "outside/victim.txt")),
    V(
        "image-size-strings",
        (DATASET, "cameras[0].image_size"),
        edit_json("dataset.json", cam0(lambda c: c.update(image_size=["a", "b"]))),
    ),
    V(
        "image-size-three",
        (DATASET, "cameras[0].image_size"),
        edit_json("dataset.json", cam0(lambda c: c.update(image_size=[1, 2, 3]))),
    ),
    V(
        "image-points-missing",
        (DATASET, "cameras[0].views[0].image_points"),
        edit_json("dataset.json", view0(lambda v: v.pop("image_points"))),
    ),
    V(
        "image-points-short",
        (DATASET, "cameras[0].views[0].image_points"),
        edit_json("dataset.json", view0(lambda v: v.update(image_points=[[1.0, 2.0]]))),
    ),
    V(
        "visible-missing",
        (DATASET, "cameras[0].views[0].visible"),
        edit_json("dataset.json", view0(lambda v: v.pop("visible"))),
    ),
    V(
        "view-index-missing",
        (DATASET, "cameras[0].views[0].index"),
        edit_json("dataset.json", view0(lambda v: v.pop("index"))),
    ),
    V("view-pose-missing", (DATASET, "cameras[0].views[0].R"), edit_json("dataset.json", view0(lambda v: v.pop("R")))),
    V(
        "distortion-missing",
        (DATASET, "cameras[0].distortion"),
        edit_json("dataset.json", cam0(lambda c: c.pop("distortion"))),
    ),
    V(
        "distortion-coeffs-string",
        (DATASET, "cameras[0].distortion"),
        edit_json("dataset.json", cam0(lambda c: c["distortion"].update(dist_coeffs="none"))),
    ),
    V("target-missing", (DATASET, "target"), edit_json("dataset.json", delkey("target"))),
    V(
        "target-type-missing",
        (DATASET, "target.type"),
        edit_json("dataset.json", lambda d: (d["target"].pop("type"), d)[1]),
    ),
    V(
        "target-type-unknown",
        (DATASET, "target.type"),
        edit_json("dataset.json", lambda d: (d["target"].update(type="hexagon"), d)[1]),
    ),
    V(
        "target-pattern-missing",
        (DATASET, "target.pattern_size"),
        edit_json("dataset.json", lambda d: (d["target"].pop("pattern_size"), d)[1]),
    ),
    V(
        "target-pattern-huge",
        (DATASET, "target.pattern_size"),
        edit_json("dataset.json", lambda d: (d["target"].update(pattern_size=[10**12, 3]), d)[1]),
    ),
    V(
        "target-points-missing",
        (DATASET, "target.object_points"),
        edit_json("dataset.json", lambda d: (d["target"].pop("object_points"), d)[1]),
    ),
    V("dataset-folder", ("{O}", "dataset.json"), mkdir("dataset.json")),
    V("dataset-fifo", ("{O}", "dataset.json"), fifo("dataset.json")),
]


@params(CASES)
def test_folder_refused(case, tmp_path, capfd, monkeypatch):
    if "emva1288" in case.id:  # without the package the command stops first at "not installed"
        pytest.importorskip("emva1288")
    check_case(case, tmp_path, capfd, monkeypatch)


# -- resume after a corrupted manifest: the frames are rendered again, nothing else changes -----
def _manifest_lines(rewrite):
    def edit(out: Path) -> None:
        lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
        (out / "manifest.jsonl").write_text("".join(rewrite(lines)))

    return edit


def _files(value):
    return lambda lines: [json.dumps({**rec, "files": value}) + "\n" for rec in lines]


RESUMED = {
    "deep-line": lambda lines: [DEEP + "\n"] + [json.dumps(r) + "\n" for r in lines[1:]],
    "files-int": _files(5),
    "files-string": _files("f_00.exr"),
    "files-outside": _files([{"path": "../outside/victim.txt", "bytes": 13, "sha256": "0" * 64}]),
    "files-absolute": _files([{"path": "/etc/hostname", "bytes": 1, "sha256": "0" * 64}]),
    "files-null-byte": _files([{"path": "f_00\u0000.exr", "bytes": 1, "sha256": "0" * 64}]),
    "files-path-int": _files([{"path": 3, "bytes": 1, "sha256": "0" * 64}]),
    "index-huge": lambda lines: [json.dumps({**r, "index": 10**30}) + "\n" for r in lines],
    "status-list": lambda lines: [json.dumps({**r, "status": ["ok"]}) + "\n" for r in lines],
    "params-garbage": lambda lines: [json.dumps({**r, "params": DEEP[:50]}) + "\n" for r in lines],
    "binary-line": lambda lines: ["\udcff".encode("utf-8", "surrogateescape").decode("latin-1") + "\n"],
}


@pytest.mark.parametrize("how", list(RESUMED), ids=list(RESUMED))
def test_resume_renders_again(how, tmp_path, capfd, monkeypatch):
    """A manifest whose records are corrupted is no reason for a traceback: those frames are
    rendered again (the documented contract, docs/batch.md) and recorded anew, and nothing outside the batch
    folder is read as a frame or changed."""
    proj = make_project(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim.txt").write_text("do not touch\n")
    out = tmp_path / "out"
    copy_of("batch", _manifest_lines(RESUMED[how]))(proj, tmp_path)
    before = snapshot(outside)
    monkeypatch.chdir(tmp_path)
    res = run_main(
        ["batch", str(proj / "sweep.toml"), "-o", str(out), "--resume", "--progress", "none", "--quiet"], capfd
    )
    assert "Traceback" not in res.err, res.err
    assert res.code == 0, res.err
    assert snapshot(outside) == before
    from lenssim.batch import manifest

    records = manifest.read(out / "manifest.jsonl")
    assert {0, 1} <= set(records) and all(manifest.verify(records[i], out) is None for i in (0, 1)), records
    assert not list(out.glob(".lenssim-tmp-*"))


# -- output folders holding links that point outside ---------------------------------------------
def test_render_replaces_links_in_the_output_folder_not_their_targets(tmp_path, capfd, monkeypatch):
    """``out/scene.exr`` and ``out/scene.json`` planted as links to a file outside: the render
    replaces the links with its files and leaves the targets alone."""
    proj = make_project(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "victim.txt"
    victim.write_text("do not touch\n")
    out = tmp_path / "out"
    out.mkdir()
    for name in ("scene.exr", "scene.json", "scene.png"):
        (out / name).symlink_to(victim)
    monkeypatch.chdir(tmp_path)
    res = run_main(["render", str(proj / "scene.toml"), "-o", str(out), "--quiet"], capfd)
    assert res.code == 0, res.err
    assert victim.read_text() == "do not touch\n"
    for name in ("scene.exr", "scene.json", "scene.png"):
        assert not (out / name).is_symlink() and (out / name).is_file()


@pytest.mark.parametrize("sub", ["images", "target", "colmap"])
def test_calib_does_not_write_through_a_linked_subfolder(sub, tmp_path, capfd, monkeypatch):
    """A dataset folder whose ``images/`` (``target/``, ``colmap/``) is a link to a folder outside:
    calib must not write there (it refuses, naming the link)."""
    proj = make_project(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / sub).symlink_to(outside, target_is_directory=True)
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    res = run_main(["calib", "make", str(proj / "calib.toml"), "-o", str(out), "--quiet"], capfd)
    assert list(outside.iterdir()) == []
    lines = [line for line in res.err.splitlines() if line.strip()]
    assert res.code == 2 and len(lines) == 1 and f"{out / sub}" in lines[0], res.err
    assert snapshot(tmp_path) == before


def test_render_into_the_scene_folder_does_not_replace_an_input(tmp_path, capfd, monkeypatch):
    """``-o`` the scene's own folder, whose texture is named like an output (``scene.png``): the
    render would overwrite its own input; it is refused, naming the file and the key."""
    from rt_helpers import obj, scene_text

    proj = make_project(tmp_path)
    (proj / "scene.png").write_bytes((proj / "tex.png").read_bytes())
    mat = '{ type = "diffuse", reflectance = { type = "bitmap", file = "scene.png" } }'
    (proj / "scene.toml").write_text(scene_text(objects=obj(material=mat)))
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    res = run_main(["render", str(proj / "scene.toml"), "-o", str(proj)], capfd)
    lines = [line for line in res.err.splitlines() if line.strip()]
    assert res.code == 2 and len(lines) == 1, res.err
    assert "scene.png" in lines[0] and "objects[0].material.reflectance.file" in lines[0], lines
    assert snapshot(tmp_path) == before
