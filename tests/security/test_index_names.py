"""Names read back from a folder's own index (a batch manifest, a ptc.json, an EMVA 1288
descriptor) cannot send lenssim to a file outside that folder."""

import json

import pytest

from lenssim.batch import manifest
from lenssim.cli import main


@pytest.mark.parametrize("path", ["../secret", "/etc/hostname", "a/../../b", ".hidden", "", None, 3])
def test_a_manifest_cannot_point_outside_its_folder(tmp_path, path):
    outside = tmp_path / "secret"
    outside.write_text("x")
    folder = tmp_path / "batch"
    folder.mkdir()
    record = {"status": "ok", "files": [{"path": path, "bytes": 1, "sha256": manifest.sha256_file(outside)}]}
    why = manifest.verify(record, folder)
    assert why is not None and "inside the folder" in why


def test_a_manifest_with_sub_folders_still_verifies(tmp_path):
    (tmp_path / "images").mkdir()
    f = tmp_path / "images" / "0000.png"
    f.write_bytes(b"abc")
    record = {"status": "ok", "files": [{"path": "images/0000.png", "bytes": 3, "sha256": manifest.sha256_file(f)}]}
    assert manifest.verify(record, tmp_path) is None


def _index(names):
    level = {"bright": names[:2], "dark": names[2:], "exposure_s": 0.01, "photons_per_pixel": 10.0}
    return {"width": 32, "height": 32, "cfa": "none", "levels": [level, level]}


@pytest.mark.parametrize(
    "names, key",
    [
        (["/etc/hostname", "b.png", "c.png", "d.png"], "levels[0].bright[0]"),
        (["a.png", "../b.png", "c.png", "d.png"], "levels[0].bright[1]"),
        (["a.png", "b.png", "c.png", "sub/../../d.png"], "levels[0].dark[1]"),
    ],
)
def test_ptc_index_names_stay_inside(tmp_path, capsys, names, key):
    (tmp_path / "ptc").mkdir()
    (tmp_path / "ptc" / "ptc.json").write_text(json.dumps(_index(names)))
    assert main(["sensor", "analyze", str(tmp_path / "ptc")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ptc.json" in err and key in err and "inside the folder" in err, err


@pytest.mark.parametrize(
    "text, key",
    [
        ("{bad", "not a ptc.json index"),
        ("[]", "JSON object"),
        ("{}", "width"),
        ('{"width": 4, "height": 4, "levels": 3}', "levels"),
        ('{"width": 4, "height": 4, "levels": [{}, {}]}', "levels[0].exposure_s"),
    ],
)
def test_malformed_ptc_index_is_one_line(tmp_path, capsys, text, key):
    (tmp_path / "ptc").mkdir()
    (tmp_path / "ptc" / "ptc.json").write_text(text)
    assert main(["sensor", "analyze", str(tmp_path / "ptc")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and key in err, err
