"""Flights over a bad radio (#12, `--impair`): the smoke mission passes its checks with a
tenth of everything lost both ways, duplicates and reordering, in lockstep; and paced, with
50 +- 20 ms of delay on top. (The rectangle at the same impairments: `docs/reliability.md`.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.cli import main

SMOKE = str(Path(__file__).resolve().parents[2] / "missions" / "smoke.toml")


@pytest.mark.parametrize(
    ("speed", "impair"),
    [
        ("max", "loss=10%,duplicate=1%,reorder=1%,seed=1"),
        ("2", "loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,seed=2"),
    ],
    ids=["lockstep", "paced"],
)
def test_the_smoke_flight_passes_over_a_bad_radio(speed, impair, tmp_path, capsys):
    status = main(["fly", SMOKE, "--speed", speed, "--impair", impair, "--log-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0, out
    assert "4 of 4 checks passed" in out
