"""Tlogs: what is written reads back record by record, a killed writer loses at most one
flush interval (on the writer's own clock, driven here), and damaged logs read as far as
they can, saying what was lost."""

from __future__ import annotations

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.tlog import FLUSH_INTERVAL, RECEIVED, SENT, TlogReader, TlogWriter

ENCODER = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def heartbeat() -> bytes:
    msg = mavlink.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3)
    return msg.pack(ENCODER)


def attitude(ms: int) -> bytes:
    return mavlink.MAVLink_attitude_message(ms, 0.1, -0.2, 0.3, 0, 0, 0).pack(ENCODER)


class FakeWall:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_records_read_back_with_their_time_and_direction(tmp_path):
    path = tmp_path / "flight.tlog"
    writer = TlogWriter(path)
    for k in range(5):
        writer.write(attitude(20 * k), SENT if k % 2 else RECEIVED, 1_700_000_000.0 + 0.02 * k)
    writer.close()
    reader = TlogReader(path)
    records = list(reader)
    assert [r.direction for r in records] == [RECEIVED, SENT, RECEIVED, SENT, RECEIVED]
    assert [r.msg.time_boot_ms for r in records] == [0, 20, 40, 60, 80]
    for k, r in enumerate(records):  # microseconds, the two low bits hold the direction
        assert r.time == pytest.approx(1_700_000_000.0 + 0.02 * k, abs=5e-6)
    assert (reader.skipped_bytes, reader.bad_packets, reader.truncated) == (0, 0, False)


def test_records_reach_the_disk_within_a_flush_interval(tmp_path):
    path = tmp_path / "flight.tlog"
    wall = FakeWall()
    writer = TlogWriter(path, wall=wall)
    try:
        writer.write(heartbeat(), RECEIVED)
        wall.t = FLUSH_INTERVAL * 0.9
        writer.write(heartbeat(), SENT)
        assert path.stat().st_size == 0  # buffered: a kill now would lose both
        wall.t = FLUSH_INTERVAL * 1.01
        writer.write(heartbeat(), RECEIVED)
        assert len(list(TlogReader(path))) == 3  # all on disk, as a killed process leaves it
    finally:
        writer.close()


def test_a_log_cut_short_reads_to_its_last_whole_record():
    data = b"".join(
        (1_700_000_000_000_000 + 4 * k).to_bytes(8, "big") + attitude(k) for k in range(10)
    )
    for cut in (1, 5, 9, 20):
        reader = TlogReader(data[:-cut])
        assert len(list(reader)) == 9 and reader.truncated


def test_damage_is_skipped_and_counted():
    one = (1_700_000_000_000_000).to_bytes(8, "big") + attitude(0)
    bad_crc = bytearray(one)
    bad_crc[-1] ^= 0xFF
    data = one + b"\x00garbage" + one + bytes(bad_crc) + one
    reader = TlogReader(data)
    records = list(reader)
    assert len(records) == 3
    assert reader.skipped_bytes == 8 and reader.bad_packets == 1 and not reader.truncated
