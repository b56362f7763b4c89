"""Shared helpers for the sensor tests: the CLI with the sensor command, and the example sensors."""

from __future__ import annotations

import pytest

from lenssim import cli
from lenssim.sensor.config import DATA_DIR, sensor_from_file

CCD_FILE = DATA_DIR / "sony_icx285al.toml"
CMOS_FILE = DATA_DIR / "nikon_d5100_cmos.toml"


@pytest.fixture
def run_cli(monkeypatch):
    """``main(argv)`` with ``lenssim.commands.sensor`` registered (until cli.py lists it itself)."""
    if "lenssim.commands.sensor" not in cli.COMMAND_MODULES:
        monkeypatch.setattr(cli, "COMMAND_MODULES", [*cli.COMMAND_MODULES, "lenssim.commands.sensor"])
    return cli.main


@pytest.fixture(scope="session")
def ccd():
    return sensor_from_file(CCD_FILE)


@pytest.fixture(scope="session")
def cmos():
    return sensor_from_file(CMOS_FILE)
