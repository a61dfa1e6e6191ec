"""Sequence numbers: each end numbers its packets on a link 0, 1, ..., 255, 0, ..., as
MAVProxy and QGroundControl expect (they count a gap as packets lost)."""

from __future__ import annotations

import itertools
from pathlib import Path

from common.mavlink.dialect import mavutil
from groundstation.cli import main
from tests.autopilot.endpoint_harness import start

ROOT = Path(__file__).resolve().parents[2]


def test_the_vehicle_numbers_its_packets_one_after_another():
    vehicle, gcs = start()
    try:
        got: list[int] = []
        while len(got) < 300:  # past one wrap of 256
            got += [m.get_seq() for m in gcs.run(1.0)]
    finally:
        gcs.close()
        vehicle.stop()
    steps = {(b - a) % 256 for a, b in itertools.pairwise(got)}
    assert steps == {1}, steps


def test_a_flights_log_shows_no_loss_as_mavproxy_counts_it(tmp_path: Path, capsys):
    assert main(["fly", str(ROOT / "missions" / "smoke.toml"), "--speed", "max",
                 "--log-dir", str(tmp_path)]) == 0  # fmt: skip
    capsys.readouterr()
    (tlog,) = tmp_path.glob("*/flight.tlog")
    # pymavlink's reader of a tlog (mavlink_connection's mmap one rescans and miscounts)
    log = mavutil.mavlogfile(str(tlog))  # counts a gap per (system, component)
    counted = 0
    while log.recv_match() is not None:
        counted += 1
    assert counted > 1000
    assert log.mav_loss == 0, f"{log.mav_loss} packets counted lost of {counted}"
