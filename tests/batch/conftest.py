"""Fixtures of the batch tests; helpers live in batch_helpers.py."""

import pytest
from batch_helpers import write_sweep


@pytest.fixture
def sweep_file(tmp_path):
    return write_sweep(tmp_path / "in")
