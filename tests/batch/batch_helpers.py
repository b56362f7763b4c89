"""Small scenes and sweeps for the batch tests (64×48, 1–4 spp: each frame takes milliseconds).

A uniquely named module (not conftest) so `from batch_helpers import ...` cannot pick up
another folder's conftest when the whole tests tree runs."""

import hashlib
import json
import textwrap
from pathlib import Path

from scene_toml import CONSTANT_1, checker_rect, pinhole, scene_toml

SCENE = "\n" + scene_toml(
    {"spp": 4, "seed": 3},
    pinhole([64, 48], [0.05, 0.12, -0.75], [0.0, 0.0, 0.0], fx_px=80.0, fy_px=80.0, principal_point_px=[31.5, 23.5]),
    objects=[
        checker_rect(),
        {
            "type": "cube",
            "position": [0.0, 0.0, 0.2],
            "scale": 0.05,
            "material": {"type": "diffuse", "reflectance": 0.5},
        },
    ],
    lights=[CONSTANT_1, {"type": "point", "position": [0.3, 0.4, -0.6], "intensity": 0.2}],
)

SWEEP = """
scene = "scene.toml"
name = "f_{index:02d}"
[set]
"render.spp" = 2
[[axes]]
kind = "zip"
[axes.values]
"camera.position" = [[0.05, 0.12, -0.75], [-0.1, 0.0, -0.7], [0.1, -0.05, -0.8]]
[[axes]]
kind = "grid"
[axes.values]
"camera.fx_px" = [70.0, 90.0]
"lights.1.intensity" = [0.1, 0.3]
"""


def write_sweep(folder: Path, sweep: str = SWEEP, scene: str = SCENE, name: str = "sweep.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml").write_text(textwrap.dedent(scene))
    path = folder / name
    path.write_text(textwrap.dedent(sweep))
    return path


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def output_digests(folder: Path) -> dict:
    """SHA-256 of every frame output (EXR, PNG, JSON), the manifest and batch info excluded."""
    return {
        p.name: digest(p)
        for p in sorted(folder.iterdir())
        if p.suffix in (".exr", ".png", ".json") and p.name != "batch.json"
    }


def manifest_lines(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "manifest.jsonl").read_text().splitlines()]
