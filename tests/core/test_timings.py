"""render.timings_s (lenssim.base.timings): every key there, ≥ 0, the laps add up to the frame's wall
time; a stage's image step is timed under its timing_key; `lenssim render --profile` prints a
table that parses."""

import json
import textwrap
import time

import pytest
from scene_toml import CONSTANT_1, pinhole, scene_toml

from lenssim.base.stage import Stage
from lenssim.base.timings import STAGE_KEYS, FrameClock, profile_table
from lenssim.cli import main
from lenssim.frame.stage_registry import registered

SCENE = "\n" + scene_toml(
    {"spp": 1},
    pinhole([32, 24], [0.0, 0.0, -0.75], [0.0, 0.0, 0.0], fx_px=40.0, fy_px=40.0, principal_point_px=[15.5, 11.5]),
    objects=[
        {
            "type": "rectangle",
            "scale": [0.15, 0.105, 1.0],
            "rotation_deg": [0.0, 180.0, 0.0],
            "material": {"type": "diffuse", "reflectance": 0.5},
        }
    ],
    lights=[CONSTANT_1],
    tables={"lens.distortion": {"model": "opencv", "k1": -0.1}},
)


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(textwrap.dedent(SCENE))
    return path


def parse_profile(text):
    lines = text.strip().splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == ["stage", "seconds"])
    rows = {}
    for line in lines[start + 1 :]:
        name, seconds, pct = line.split()
        rows[name] = (float(seconds), float(pct.rstrip("%")))
    return rows


def test_render_truth_has_every_timing_and_they_add_up(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", str(scene_file), "-o", str(out), "--profile"]) == 0
    rows = parse_profile(capsys.readouterr().out)
    render = json.loads((out / "tiny.json").read_text())["render"]
    t = render["timings_s"]
    assert list(t) == list(STAGE_KEYS)
    assert all(v >= 0 for v in t.values())
    assert t["render"] > 0 and t["lens"] > 0 and t["write"] > 0  # the warp ran, the files were written
    assert sum(v for k, v in t.items() if k != "write") == pytest.approx(render["wall_time_s"], abs=1e-9)
    # the table: every key, the seconds of the truth (4 decimals), % of the sum, a total line
    assert list(rows) == [*STAGE_KEYS, "total"]
    total = sum(t.values())
    for k in STAGE_KEYS:
        assert rows[k][0] == pytest.approx(t[k], abs=5e-5)
        assert rows[k][1] == pytest.approx(100 * t[k] / total, abs=0.05)
    assert rows["total"] == (pytest.approx(total, abs=5e-5), 100.0)
    # the EXR header's truth leaves the timings out (the same seed gives the same bytes)
    from lenssim.base.exr import read_exr

    header_truth = json.loads(read_exr(out / "tiny.exr")[1]["lenssim_truth"])
    assert "timings_s" not in header_truth["render"] and "wall_time_s" not in header_truth["render"]


class Slow(Stage):
    """An image step that takes ≥ 50 ms, timed under its own key."""

    name = "slow_test_stage"
    timing_key = "diffraction"

    @classmethod
    def from_scene(cls, scene):
        return cls()

    def apply(self, image, ctx):
        time.sleep(0.05)
        return image


def test_a_stage_is_timed_under_its_timing_key(scene_file):
    import lenssim
    from lenssim.frame.pipeline import render_frame

    with registered(Slow, before="sensor"):
        result = render_frame(lenssim.load(scene_file))
    t = result.timings_s
    assert t["diffraction"] >= 0.05 and t["lens"] < t["diffraction"]
    assert result.truth["render"]["timings_s"]["diffraction"] == t["diffraction"]
    assert "diffraction" in profile_table(t)


def test_the_clock_leaves_a_callers_kernel_history_alone():
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        clock = FrameClock()
        clock.lap("render")
        assert clock.stop()["compile"] == 0.0
        assert dr.flag(dr.JitFlag.KernelHistory)  # still on: the caller's
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        dr.kernel_history()
    clock = FrameClock()
    assert dr.flag(dr.JitFlag.KernelHistory)
    clock.stop()
    assert not dr.flag(dr.JitFlag.KernelHistory)


def test_profile_table_percentages():
    text = profile_table({"load": 1.0, "compile": 0.0, "render": 2.0, "lens": 0.5, "sensor": 0.0, "write": 0.5})
    rows = parse_profile(text)
    assert rows["render"] == (2.0, 50.0) and rows["total"] == (4.0, 100.0)
