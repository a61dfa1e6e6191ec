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


def test_frames_check_every_crc_and_agree_with_the_decoded_records(tmp_path):
    path = tmp_path / "flight.tlog"
    writer = TlogWriter(path)
    for k in range(6):
        writer.write(attitude(20 * k) if k % 2 else heartbeat(), RECEIVED, 1_700_000_000.0 + k)
    writer.close()
    data = bytearray(path.read_bytes())
    good = list(TlogReader(bytes(data)).frames())
    assert [f.msgid for f in good] == [0, 30, 0, 30, 0, 30]
    assert [f.time for f in good] == [r.time for r in TlogReader(bytes(data))]
    fourth = sum(8 + len(f.raw) for f in good[:3])
    data[fourth + 8 + 12] ^= 0xFF  # a payload byte of the fourth record
    reader = TlogReader(bytes(data))
    frames = list(reader.frames())
    assert len(frames) == 5 and reader.bad_packets == 1


class FullDisk:
    """A file on a disk with `space` bytes free (none at first: every write is refused,
    ENOSPC), which takes at most 100 bytes per call (short writes, as a busy disk gives)."""

    def __init__(self, inner) -> None:
        self.inner, self.space = inner, 0
        self.refused = 0

    def write(self, data) -> int:
        if not self.space:
            self.refused += 1
            raise OSError(28, "No space left on device")
        n = self.inner.write(bytes(data[: min(self.space, 100)]))
        self.space -= n
        return n

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_a_full_disk_is_said_and_loses_nothing_once_it_has_room(tmp_path, caplog):
    path = tmp_path / "flight.tlog"
    wall = FakeWall()
    writer = TlogWriter(path, wall=wall)
    disk = FullDisk(writer._file)
    writer._file = disk
    try:
        for k in range(200):  # 4 s at 50 Hz; the flushes fail: the caller never knows
            wall.t = 0.02 * k
            writer.write(attitude(20 * k), SENT, 1_700_000_000.0 + 0.02 * k)
        assert disk.refused >= 7 and path.stat().st_size == 0
        assert writer.problem is not None and "No space left" in writer.problem
        assert sum("cannot write" in r.message for r in caplog.records) == 1  # said once
        disk.space = 10**6  # room again
        wall.t = 5.0
        writer.flush()
        assert writer.problem is None and writer.lost == 0
    finally:
        writer.close()
    records = list(TlogReader(path))
    assert [r.msg.time_boot_ms for r in records] == [20 * k for k in range(200)]


def test_a_backlog_over_its_limit_counts_what_it_drops(tmp_path, monkeypatch):
    monkeypatch.setattr("common.mavlink.tlog.MAX_BACKLOG", 1000)
    wall = FakeWall()
    writer = TlogWriter(tmp_path / "flight.tlog", wall=wall)
    writer._file = FullDisk(writer._file)
    size = 8 + len(attitude(0))
    for k in range(100):
        writer.write(attitude(k), SENT)
    kept = 1000 // size
    assert writer.records == kept and writer.lost == 100 - kept
    writer._file.space = size + 3  # one record and a bit of the next, then full for good
    writer.close()
    assert writer.lost == 100 - 1  # the one written is the only one not lost
    assert len(list(TlogReader(tmp_path / "flight.tlog"))) == 1


@pytest.mark.parametrize("tail", [b"\xfd", b"\xfe\x09", b"\xfd\x09"])
def test_a_record_cut_inside_its_header_ends_the_log(tail):
    # found by tests/test_fuzz.py: this once raised IndexError
    one = (1_700_000_000_000_000).to_bytes(8, "big") + attitude(0)
    reader = TlogReader(one + bytes(8) + tail)
    assert len(list(reader)) == 1 and reader.truncated
    assert len(list(TlogReader(one + bytes(8) + tail).frames())) == 1
