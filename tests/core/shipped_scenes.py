"""The scene files shipped in scenes/, and the overrides that render one small and fast."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))

#: Shipped scenes whose only content is a point source (the pinhole study's point target): a
#: smaller frame would miss it.
POINT_SCENES = {"pinhole_definition"}


def small_overrides(scene, factor: int = 8, spp: int = 1) -> list[str]:
    """``--set`` overrides that render ``scene`` (loaded) ``factor`` times smaller on each side, with
    its intrinsics in pixels scaled alike, at ``spp`` samples per pixel."""
    w, h = scene.camera.width, scene.camera.height
    overrides = [f"camera.resolution=[{w // factor}, {h // factor}]", f"render.spp={spp}"]
    cam = scene.raw["camera"]
    for key in ("fx_px", "fy_px"):
        if key in cam:
            overrides.append(f"camera.{key}={cam[key] / factor}")
    if "principal_point_px" in cam:
        overrides.append(f"camera.principal_point_px=[{scene.camera.cx / factor}, {scene.camera.cy / factor}]")
    return overrides
