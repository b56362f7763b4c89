"""Usage errors of every command are one line (``lenssim <cmd>: error: ... (see ... --help)``,
exit 2, no usage block), like every other bad input; --help and --version still print in full."""

import pytest
from cmd_helpers import assert_refused, case

from lenssim.cli import main

COMMANDS = [
    "render",
    "doctor",
    "sensor",
    "sensor ptc",
    "sensor analyze",
    "sensor flat",
    "sensor show",
    "sensor list",
    "batch",
    "calib",
    "calib make",
    "calib verify",
    "dof",
    "dolly",
]

#: Each command with the arguments it requires (none of the files exist: argparse refuses first).
WITH_ARGS = {
    "render": "render s.toml",
    "doctor": "doctor",
    "sensor": "sensor list",
    "sensor ptc": "sensor ptc s -o o",
    "sensor analyze": "sensor analyze d",
    "sensor flat": "sensor flat s -o o",
    "sensor show": "sensor show s",
    "sensor list": "sensor list",
    "batch": "batch s.toml",
    "calib": "calib make s.toml",
    "calib make": "calib make s.toml",
    "calib verify": "calib verify d",
    "dof": "dof s.toml",
    "dolly": "dolly s.toml",
}

CASES = [
    case("no-command", [], "lenssim", "COMMAND"),
    case("unknown-command", "rendr", "lenssim", "rendr"),
    case("unknown-top-option", "--bogus render s.toml", "--bogus"),
]
CASES += [
    case(f"{cmd.replace(' ', '-')}-unknown-flag", f"{WITH_ARGS[cmd]} --bogus-flag", "--bogus-flag") for cmd in COMMANDS
]
CASES += [
    case(f"{cmd.replace(' ', '-')}-missing-argument", cmd, f"lenssim {cmd}", "required")
    for cmd in (
        "render",
        "sensor",
        "sensor ptc",
        "sensor analyze",
        "sensor flat",
        "sensor show",
        "batch",
        "calib",
        "calib make",
        "calib verify",
        "dolly",
    )
]


@pytest.mark.parametrize("c", CASES, ids=str)
def test_usage_error_is_one_line(tmp_path, capsys, monkeypatch, c):
    line = assert_refused(tmp_path, capsys, monkeypatch, c)
    assert "usage:" not in line and "--help" in line


@pytest.mark.parametrize("cmd", [""] + COMMANDS)
def test_help_still_prints_usage(capsys, cmd):
    assert main(cmd.split() + ["--help"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("usage: lenssim") and len(captured.out.splitlines()) > 3
    assert captured.err == ""


def test_main_returns_zero_for_help_and_version(capsys):
    assert main(["render", "--help"]) == 0
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert "usage: lenssim render" in out and "lenssim " in out.splitlines()[-1]
