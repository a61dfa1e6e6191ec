"""The bridge's serial port and poll schedule: port specs and errors, an adapter plugged
back, bad CRCs losing the link and good frames finding it again, the schedule against the
baud, and GPS fixes read at the receiver's phase."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import serial

from asctec.packets import GpsData, LLStatus
from asctec.protocol import encode_packet
from bridge.llp_link import REOPEN_EVERY, BridgeError, LlpLink, open_serial, parse_serial_spec
from bridge.schedule import LOAD_LIMIT, FixTracker, PollSchedule


def test_serial_specs():
    assert parse_serial_spec("/dev/ttyUSB0:115200") == ("/dev/ttyUSB0", 115200)
    assert parse_serial_spec("/dev/ttyUSB0") == ("/dev/ttyUSB0", 57600)
    assert parse_serial_spec("socket://127.0.0.1:5760") == ("socket://127.0.0.1:5760", 57600)
    assert parse_serial_spec("socket://127.0.0.1:5760", 115200)[1] == 115200
    url = "socket://127.0.0.1:5760?logging=debug"  # pyserial's options after the port
    assert parse_serial_spec(url) == (url, 57600)
    with pytest.raises(BridgeError, match="a port from 1 to 65535"):
        parse_serial_spec("socket://127.0.0.1:99999?logging=debug")
    with pytest.raises(BridgeError, match="baud 12345"):
        parse_serial_spec("/dev/ttyUSB0:12345")


def test_port_errors_name_the_port_and_the_reason(tmp_path):
    with pytest.raises(BridgeError, match=r"/nonexistent/tty: no such device"):
        open_serial("/nonexistent/tty", 57600)
    plain = tmp_path / "not-a-tty"
    plain.write_text("")
    with pytest.raises(BridgeError, match="not a serial device"):
        open_serial(str(plain), 57600)
    master, slave = os.openpty()
    path = os.ttyname(slave)
    first = open_serial(path, 57600)
    try:
        with pytest.raises(BridgeError, match="busy"):
            open_serial(path, 57600)
    finally:
        first.close()
        os.close(master)
        os.close(slave)


class _QuietPort:
    def read(self, n: int) -> bytes:
        time.sleep(0.01)
        return b""

    def write(self, data: bytes) -> int:
        return len(data)

    def cancel_read(self) -> None:
        pass

    def close(self) -> None:
        pass


class _UnpluggedPort(_QuietPort):
    """A USB adapter pulled out (every read and open fails) until `plugged` again; counts
    the reads that failed and the opens tried."""

    def __init__(self) -> None:
        self.plugged = True
        self.is_open = True
        self.failed_reads = 0
        self.tries = 0
        self.opens = 0

    def read(self, n: int) -> bytes:
        if not (self.plugged and self.is_open):
            self.failed_reads += 1
            time.sleep(0.001)
            raise serial.SerialException("device reports readiness to read but returned no data")
        return super().read(n)

    def close(self) -> None:
        self.is_open = False

    def open(self) -> None:
        self.tries += 1
        if not self.plugged:
            raise serial.SerialException("[Errno 2] could not open port /dev/ttyUSB0")
        self.is_open = True
        self.opens += 1


def _eventually(condition, what: str, patience: float = 5.0) -> None:
    """Wait (real time) for the link's reader thread to do something."""
    end = time.monotonic() + patience
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {patience:g} s")
        time.sleep(0.001)


def test_an_adapter_plugged_back_is_opened_again():
    # GIVEN an adapter pulled out: every read fails, from the clock's 100.0 s on
    # THEN the link tries to open it again once reads have failed for REOPEN_EVERY s on its
    #   clock, not before; that try fails while it is out; plugged back, the next try a
    #   REOPEN_EVERY later opens it
    wall = [100.0]
    port = _UnpluggedPort()
    link = LlpLink(port, clock=lambda: wall[0])

    def reader_looked() -> None:
        """Wait until the reader has failed a read after one of its looks at the clock as it
        is now (the read after next: the next may follow a look before the clock moved)."""
        seen = port.failed_reads
        _eventually(lambda: port.failed_reads >= seen + 2, "two more failed reads")

    try:
        port.plugged = False
        reader_looked()  # reads failing since 100.0 s
        wall[0] = 100.0 + REOPEN_EVERY - 0.01
        reader_looked()
        assert port.tries == 0  # not yet
        wall[0] = 100.0 + REOPEN_EVERY
        _eventually(lambda: port.tries == 1, "a try to open it again")
        reader_looked()
        assert port.opens == 0 and not port.is_open and link.counters.reopens == 0
        port.plugged = True
        reader_looked()
        assert port.tries == 1  # the next try is a REOPEN_EVERY after the last
        wall[0] = 100.0 + 2 * REOPEN_EVERY
        _eventually(lambda: link.counters.reopens == 1, "the port opened again")
        assert port.tries == 2 and port.opens == 1 and port.is_open
    finally:
        link.close()


def test_a_run_of_bad_crcs_loses_the_link_and_good_frames_find_it_again():
    now = [0.0]
    link = LlpLink(_QuietPort(), clock=lambda: now[0])
    good = encode_packet(LLStatus(motors_on=1))
    try:
        for k in range(50):  # 1.25 s of good frames
            now[0] = k * 0.025
            link.receive(good)
            link.check_health()
        assert not link.lost
        bad = bytearray(good)
        bad[8] ^= 0xFF
        for _ in range(5):
            link.receive(bytes(bad))
        assert link.check_health() and link.errors == 6  # 5 CRC errors and the loss
        for k in range(20):
            now[0] = 1.3 + k * 0.025
            link.receive(good)
        assert link.check_health()  # not yet: 1 s of good frames first
        for k in range(30):
            now[0] = 1.8 + k * 0.025
            link.receive(good)
        assert not link.check_health()
    finally:
        link.close()


def test_the_schedule_fits_the_baud():
    slow, fast = PollSchedule(57600), PollSchedule(115200)
    assert slow.rate == 25 and slow.load <= LOAD_LIMIT  # 40 Hz would need 87 % in flight
    assert fast.rate == 50 and fast.load < 0.6
    masks = [slow.mask(k, gps=False) for k in range(50)]
    assert all(m & 0x0004 for m in masks)  # IMU_CALCDATA every cycle
    ground = [k for k, m in enumerate(masks) if m & 0x0001]
    assert set(np.diff(ground)) == {12}  # LL_STATUS at 2 Hz on the ground
    for schedule in (slow, fast):  # in flight: a 0.1 s flick of the switch falls between none
        flying = [k for k in range(50) if schedule.mask(k, False, status_fast=True) & 1]
        assert max(np.diff(flying)) / schedule.rate <= 0.08
    assert slow.mask(3, gps=True) & 0x0080
    with pytest.raises(ValueError, match="too slow"):
        PollSchedule(9600)


def fix(n: int) -> GpsData:
    return GpsData(latitude=310252000 + n, longitude=1214337000, status=3, heading=n * 7)


@pytest.mark.parametrize("phase_ms", [0, 3, 11, 19, 24])
def test_the_fix_tracker_locks_onto_the_receivers_phase(phase_ms):
    """A 5 Hz receiver at any phase against a 40 Hz cycle: after the first second each fix
    is read within a cycle of appearing, at about one poll per fix."""
    cycle, tracker = 0.025, FixTracker(0.025)
    polls, lags = 0, []
    answered: list[tuple[float, int]] = []
    for k in range(400):  # 10 s of cycles
        now = k * cycle
        n = int((now - phase_ms * 1e-3 + 1e-9) // 0.2)  # the receiver's fix number now
        for t, m in answered:  # replies come a cycle later
            tracker.seen(fix(m))
            if now > 2.0 and m != getattr(tracker, "_lag_n", None):
                tracker._lag_n = m
                lags.append(t - (m * 0.2 + phase_ms * 1e-3))
        answered = []
        if tracker.wanted(now):
            polls += now > 2.0
            answered.append((now, n))
    assert tracker.locked
    assert max(lags) < cycle + 1e-9, lags  # read within a cycle of the fix
    assert polls / 40 < 1.3  # 40 fixes in the last 8 s


def test_a_receiver_that_repeats_itself_is_polled_once_per_period():
    tracker = FixTracker(0.025)
    polls = sum(tracker.wanted(k * 0.025) and (tracker.seen(fix(0)) or True) for k in range(400))
    assert polls <= 60 and not tracker.locked
