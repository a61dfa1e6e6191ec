"""The setpoint streamer: absolute deadlines (no drift over 10 minutes), late ticks recorded
and never bunched, the rate range, and stamped setpoints in lockstep."""

import itertools
import math
import threading

import pytest

from common.frames import ned_to_enu
from groundstation.flight.streamer import SetpointStreamer, setpoint_message
from groundstation.trajectories import GoTo, Hover


class FakeLink:
    def __init__(self):
        self.target = (1, 1)
        self.sent = []

    def send(self, msg, flush=True):
        self.sent.append(msg)

    def flush(self):
        pass


class FakeClock:
    """A wall clock the test controls: sleeping moves time; `stall` adds a delay."""

    lockstep = False

    def __init__(self):
        self.t = 0.0
        self.stalls = {}  # tick index -> seconds the thread oversleeps there
        self.calls = 0

    def now(self):
        return self.t

    def sleep_until(self, t):
        self.calls += 1
        late = self.t - t
        if late > 0:
            return late
        self.t = t + self.stalls.pop(self.calls, 0.0)
        return self.t - t


def run_ticks(streamer, n):
    """Run the real-time loop's ticks until n deadlines have passed (no thread)."""
    streamer.begin()
    while streamer.sent + streamer.skipped < n:
        streamer.step()


def test_ten_minutes_at_50_hz_is_30000_setpoints_without_drift():
    link, clock = FakeLink(), FakeClock()
    s = SetpointStreamer(link, clock, 50.0)
    s.set_source(lambda t: Hover((0, 0, 3), 1.0).sample(t))
    run_ticks(s, 30000)
    assert s.sent == 30000
    assert clock.now() == pytest.approx(599.98, abs=1e-6)  # deadline of the last tick
    assert s.stats().drift == 0.0


def test_late_ticks_are_recorded_and_missed_ones_skipped_not_bunched():
    link, clock = FakeLink(), FakeClock()
    s = SetpointStreamer(link, clock, 50.0)
    s.set_source(lambda t: Hover((0, 0, 3), 1.0).sample(t))
    clock.stalls = {10: 0.005, 20: 0.065}  # 5 ms late once; 65 ms (3 periods) once
    run_ticks(s, 100)
    assert s.late >= 2
    assert s.skipped == 3
    stamps = [m.time_boot_ms for m in link.sent]
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert min(gaps) >= 20  # never two setpoints for one deadline
    assert stamps == sorted(set(stamps))


def test_the_rate_is_checked():
    for bad in (0.5, 250.0):
        with pytest.raises(ValueError, match="1-200 Hz"):
            SetpointStreamer(FakeLink(), FakeClock(), bad)


def test_no_source_sends_nothing():
    link, clock = FakeLink(), FakeClock()
    s = SetpointStreamer(link, clock, 50.0)
    s._t0 = 0.0
    s._send(0.0)
    assert link.sent == []


def test_setpoint_message_is_ned_with_feed_forward():
    g = GoTo((0, 0, 3), (10, 0, 3), 1.0)
    sp = g.sample(3.0)
    m = setpoint_message(sp, 1234, (1, 1))
    assert m.coordinate_frame == 1 and m.type_mask == 0x0800
    assert ned_to_enu((m.x, m.y, m.z)) == pytest.approx(sp.pos)
    assert ned_to_enu((m.vx, m.vy, m.vz)) == pytest.approx(sp.vel)
    assert m.yaw == pytest.approx(math.pi / 2)  # facing east: heading 90 deg
    assert m.time_boot_ms == 1234


class LockstepClock(FakeClock):
    lockstep = True

    def __init__(self):
        super().__init__()
        self.grants = []

    def sleep_until(self, t):
        self.grants.append(t)
        self.t = t
        return 0.0


def test_lockstep_sends_a_ticks_setpoints_stamped_then_grants():
    link, clock = FakeLink(), LockstepClock()
    s = SetpointStreamer(link, clock, 50.0)
    s.set_source(lambda t: Hover((0, 0, 3), 1.0).sample(t))
    s.advance(0.1)
    s.advance(0.2)
    assert [m.time_boot_ms for m in link.sent] == list(range(0, 201, 20))
    assert clock.grants == [0.1, 0.2]


def test_real_time_thread_starts_and_stops():
    link, clock = FakeLink(), FakeClock()
    s = SetpointStreamer(link, clock, 200.0)
    s.set_source(lambda t: Hover((0, 0, 3), 1.0).sample(t))
    lock = threading.Event()
    s.start()
    lock.wait(0.05)
    s.stop()
    assert s.sent > 0
