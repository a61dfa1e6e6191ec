"""Flights over a bad radio (#12, `--impair`): the smoke mission passes its checks with a
tenth of everything lost both ways, duplicates and reordering, in lockstep; and paced, with
50 +- 20 ms of delay on top; the whole parameter list arrives with a fifth lost both ways.
(The rectangle at the same impairments: `docs/reliability.md`.)"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from common.mavlink.impair import parse_impairment
from groundstation.cli import main
from groundstation.session import open_session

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


def test_the_full_parameter_list_arrives_at_a_fifth_lost_both_ways():
    session = open_session(None, math.inf, impairment=parse_impairment("loss=20%,seed=5"))
    try:
        table = session.vehicle.server.endpoint.parameters.table
        for _ in range(5):  # several datagrams of values each: some lost, some not
            params = session.params.get_all()
            assert len(params) == len(table)  # every one, re-asked by index when lost
            assert params["HB_VEL_P"] == pytest.approx(table.params.controller.vel_p)
        assert session.params.retries > 0
    finally:
        session.close()
