"""What the tests of `report`, `identify` and `tune` share: the repository's root, the
committed log from another writer with known answers (tests/data/make_synthetic_tlog.py),
and the ground station run as a command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SYNTHETIC = ROOT / "tests/data/synthetic_flight.tlog"


def groundstation(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
