"""A flood of new UDP ports (27,000, as the security review registered) against a vehicle in
real time: with signing on, an unsigned RADIO_STATUS from each makes none of them a peer
(the old code streamed its telemetry to every one, at 60 % of a core); without signing,
heartbeats fill `PEER_MAX` places and no more. Either way the vehicle keeps to the wall
clock and answers its ground station (`bench/peer_flood.py` measures it, old against new)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.peer_flood import KEY, flood_once

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned"])
def test_a_flood_of_new_ports_leaves_the_vehicle_on_time(signed, tmp_path):
    key_file = None
    if signed:
        key_file = tmp_path / "key"
        key_file.write_text(KEY.hex())
        key_file.chmod(0o600)
    f = flood_once(ROOT, 27_000, key_file, settle=1.0, after=4.0)
    if signed:
        assert f.to_attacker == 0  # none of the first 100 ports is sent anything
    else:
        assert f.to_attacker > 0  # some of them got places: a stranger is served unsigned
    assert f.cpu < 20  # idle is about 3 %
    assert abs(f.lag_end - f.lag_start) < 0.1 and abs(f.lag_end) < 0.25
    assert f.answered
