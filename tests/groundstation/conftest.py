"""Fixtures of the ground station's tests: the identification mission flown once per run,
for the tests of `report` and `identify` that read its log."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.groundstation.analysis_helpers import ROOT, groundstation


@pytest.fixture(scope="session")
def flown(tmp_path_factory) -> Path:
    """The identification mission flown in fast mode: its flight directory."""
    logs = tmp_path_factory.mktemp("logs")
    done = groundstation(
        "fly", str(ROOT / "missions/identify_speed.toml"), "--speed", "max", "--log-dir", str(logs)
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return next(logs.glob("*/flight.tlog")).parent
