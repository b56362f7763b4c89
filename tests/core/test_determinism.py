"""Same seed → byte-identical image files; another seed → a different image."""

import hashlib
import json

from scene_toml import DIFFUSE_RED, DIM, POINT_8, pinhole, scene_toml

from lenssim.cli import main

SCENE = "\n" + scene_toml(
    {"spp": 4},
    pinhole(
        [48, 32],
        [0.1, 0.2, -2],
        model="thinlens",
        focal_length_mm=35.0,
        sensor_width_mm=24.0,
        f_number=2.0,
        focus_distance_m=2.0,
    ),
    objects=[{"type": "cube", "scale": 0.4, "rotation_deg": [20, 30, 0], "material": DIFFUSE_RED}],
    lights=[POINT_8, DIM],
)


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    scene = tmp_path / "d.toml"
    scene.write_text(SCENE)
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        assert main(["render", str(scene), "-o", str(tmp_path / name), "--seed", str(seed), "--quiet", "--depth"]) == 0
    for ext in ("exr", "png"):
        assert digest(tmp_path / "a" / f"d.{ext}") == digest(tmp_path / "b" / f"d.{ext}")
        assert digest(tmp_path / "a" / f"d.{ext}") != digest(tmp_path / "c" / f"d.{ext}")
    ta = json.loads((tmp_path / "a" / "d.json").read_text())
    tb = json.loads((tmp_path / "b" / "d.json").read_text())
    for t in (ta, tb):  # the wall time and where it went (render.timings_s) are the only differences
        t["render"].pop("wall_time_s"), t["render"].pop("timings_s")
    assert ta == tb
