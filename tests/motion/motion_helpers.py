"""Shared scenes for the motion tests (a uniquely named module, not conftest, so that
`from motion_helpers import ...` cannot pick up another folder's helpers)."""

from scene_toml import CONSTANT, pinhole, scene_toml

#: a rolling-shutter sphere scene for the command line's refusals: ``{shutter}`` adds keys to
#: [camera.shutter], ``{motion}`` is the body of [camera.motion]
CLI_SCENE = (
    scene_toml(
        {"spp": 1},
        pinhole([32, 24], [0.0, 0.0, -2.0], [0.0, 0.0, 0.0], fx_px=40.0),
        objects=[{"type": "sphere", "radius": 0.5}],
        lights=[CONSTANT],
        tables={"camera.shutter": {"type": "rolling", "exposure_ms": 2.0}},
    )
    + "{shutter}\n[camera.motion]\n{motion}\n"
)
