"""A trajectory (keyframes or a CSV file) must hold the exposure: a frame, or a sequence of frames,
exposed outside the trajectory's times is refused in one line naming the file (or the
keyframes) and both time ranges, unless ``camera.motion.hold_ends = true`` asks for the first
and last poses to be held there. A constant velocity holds every time.
"""

from __future__ import annotations

import json

import pytest

from lenssim.cli import main

#: The issue's file: rows from t = 10.00 to 10.10 s.
LATE = "t,px,py,pz,qw,qx,qy,qz\n10.00,0,0,-2,1,0,0,0\n10.05,0.01,0,-2,1,0,0,0\n10.10,0.02,0,-2,1,0,0,0\n"
EARLY = LATE.replace("10.00,", "0.00,").replace("10.05,", "0.05,").replace("10.10,", "0.10,")
KEYFRAMES = (
    "[[camera.motion.keyframes]]\ntime_s = 0.0\nposition = [0, 0, -2]\nlook_at = [0, 0, 0]\n"
    "[[camera.motion.keyframes]]\ntime_s = 0.1\nposition = [0.02, 0, -2]\nlook_at = [0.02, 0, 0]\n"
)


def scene(motion: str, shutter: str = 'type = "global"\nexposure_ms = 20.0\n') -> str:
    return (
        '[render]\nspp = 1\n[camera]\nmodel = "pinhole"\nresolution = [16, 12]\nfocal_length_mm = 35.0\n'
        "sensor_width_mm = 36.0\nposition = [0, 0, -2]\nlook_at = [0, 0, 0]\n"
        f"[camera.shutter]\n{shutter}[camera.motion]\n{motion}"
        '[[objects]]\ntype = "sphere"\nradius = 0.5\n[[lights]]\ntype = "constant"\n'
    )


def run(tmp_path, capsys, monkeypatch, text: str, *args, csv: str = LATE, command="render"):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "traj.csv").write_text(csv)
    (tmp_path / "s.toml").write_text(text)
    capsys.readouterr()
    rc = main([command, "s.toml", "-o", "out", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def refused_line(rc, out, err, tmp_path) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and "Traceback" not in err and len(lines) == 1 and not out, (rc, err)
    assert not (tmp_path / "out").exists()
    return lines[0]


def test_the_issue_s_file_is_refused_naming_the_file_and_both_ranges(tmp_path, capsys, monkeypatch):
    line = refused_line(*run(tmp_path, capsys, monkeypatch, scene('file = "traj.csv"\n')), tmp_path)
    assert line.startswith(
        "lenssim: error: s.toml: camera.motion.file: traj.csv covers t = 10 … 10.1 s, but the "
        "frame is exposed from t = 0 to 0.02 s"
    ), line
    assert "camera.motion.hold_ends = true" in line, line


def test_hold_ends_renders_at_the_first_pose(tmp_path, capsys, monkeypatch):
    """The exposure (0 … 20 ms) before the file's first row (t = 10 s, centre x = 0.3 m): the
    camera rests there, t = −R·c = (−0.3, 0, 2) through the exposure, and does not move."""
    held = LATE.replace("10.00,0,0,-2", "10.00,0.3,0,-2")
    rc, _, err = run(tmp_path, capsys, monkeypatch, scene('file = "traj.csv"\nhold_ends = true\n'), csv=held)
    assert rc == 0, err
    exposure = json.loads((tmp_path / "out" / "s.json").read_text())["exposure"]
    assert exposure["shutter"]["window_s"] == pytest.approx([0.0, 0.02])
    assert [v for row in exposure["t"] for v in row] == pytest.approx([-0.3, 0.0, 2.0] * 3, abs=1e-12)
    assert exposure["imu"]["linear_velocity_world_m_s"] == [[0.0, 0.0, 0.0]] * 3


@pytest.mark.parametrize("open_ms, covered", [(0.0, True), (80.0, True), (80.5, False), (10000.0, False)])
def test_a_file_of_the_exposure_s_times_renders_and_others_are_refused(tmp_path, capsys, monkeypatch, open_ms, covered):
    """EARLY covers 0 … 0.1 s; the 20 ms exposure opening at 80 ms ends on its last row
    (0.08 + 0.02 rounds to 0.09999999999999999 or 0.1: both are covered)."""
    text = scene('file = "traj.csv"\n', f'type = "global"\nopen_ms = {open_ms}\nexposure_ms = 20.0\n')
    rc, out, err = run(tmp_path, capsys, monkeypatch, text, csv=EARLY)
    if covered:
        assert rc == 0, err
    else:
        line = refused_line(rc, out, err, tmp_path)
        assert "traj.csv covers t = 0 … 0.1 s" in line and f"from t = {open_ms * 1e-3:g} to" in line, line


def test_a_rolling_readout_counts_in_the_window(tmp_path, capsys, monkeypatch):
    """12 rows 5 ms apart read out over 55 ms: 60 ms + 20 ms exposure ends at 0.135 s > 0.1 s."""
    shutter = 'type = "rolling"\nopen_ms = 60.0\nexposure_ms = 20.0\nline_delay_us = 5000.0\n'
    line = refused_line(*run(tmp_path, capsys, monkeypatch, scene('file = "traj.csv"\n', shutter), csv=EARLY), tmp_path)
    assert "covers t = 0 … 0.1 s, but the frame is exposed from t = 0.06 to 0.135 s" in line, line


def test_keyframes_are_held_to_their_times_too(tmp_path, capsys, monkeypatch):
    text = scene(KEYFRAMES, 'type = "global"\nopen_ms = 200.0\nexposure_ms = 20.0\n')
    line = refused_line(*run(tmp_path, capsys, monkeypatch, text), tmp_path)
    assert line.startswith(
        "lenssim: error: s.toml: camera.motion.keyframes: the keyframes cover t = 0 … 0.1 s, but "
        "the frame is exposed from t = 0.2 to 0.22 s"
    ), line
    text = scene(
        KEYFRAMES.replace("[[camera", "hold_ends = true\n[[camera", 1),
        'type = "global"\nopen_ms = 200.0\nexposure_ms = 20.0\n',
    )
    rc, _, err = run(tmp_path, capsys, monkeypatch, text)
    assert rc == 0, err


def test_hold_ends_does_not_apply_to_a_constant_velocity(tmp_path, capsys, monkeypatch):
    text = scene("linear_velocity_m_s = [0.1, 0, 0]\nhold_ends = true\n")
    line = refused_line(*run(tmp_path, capsys, monkeypatch, text), tmp_path)
    assert line.startswith("lenssim: error: s.toml: camera.motion.hold_ends: only applies to keyframes and a file"), (
        line
    )


def test_a_sequence_longer_than_its_file_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    """Frames at 50 fps from 10 s: 6 frames end at 10.12 s, past the file's 10.1 s."""
    text = scene('file = "traj.csv"\n', 'type = "global"\nopen_ms = 10000.0\nexposure_ms = 19.5\n')
    line = refused_line(
        *run(
            tmp_path,
            capsys,
            monkeypatch,
            text,
            "--fps",
            "50",
            "--duration",
            "0.12",
            "--format",
            "none",
            command="sequence",
        ),
        tmp_path,
    )
    assert (
        "traj.csv covers t = 10 … 10.1 s, but the sequence's 6 frames at --fps 50 are exposed from t = 10 to 10.1195 s"
    ) in line and "a shorter --duration" in line, line


def test_a_sequence_phase_given_by_set_is_the_first_frame_s(tmp_path, capsys, monkeypatch):
    """--set camera.shutter.open_ms = 10000 moves every frame into the file's times (the batch
    checks its base scene with the first frame's opening, not the scene file's 0)."""
    text = scene('file = "traj.csv"\n', 'type = "global"\nexposure_ms = 19.5\n')
    rc, _, err = run(
        tmp_path,
        capsys,
        monkeypatch,
        text,
        "--fps",
        "50",
        "--duration",
        "0.04",
        "--format",
        "none",
        "--set",
        "camera.shutter.open_ms=10000",
        "--progress",
        "none",
        command="sequence",
    )
    assert rc == 0, err
    rows = (tmp_path / "out" / "sequence.csv").read_text().splitlines()[1:]
    assert [float(r.split(",")[2]) for r in rows] == pytest.approx([10.0, 10.02])
