"""The flight core's parts on their own: the trajectory player (home offset, pause, resume,
progress), the geofence, the time driver, and the offboard entry (setpoints first)."""

from __future__ import annotations

import numpy as np
import pytest

from common.mavlink.px4 import Px4Mode
from groundstation.flight.driver import TimeDriver
from groundstation.flight.fence import Geofence
from groundstation.flight.offboard import LEAD_IN, enter_offboard
from groundstation.flight.player import TrajectoryPlayer
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.trajectories import GoTo

HOME = np.array([10.0, -5.0, 1.0])


def ramp() -> GoTo:
    return GoTo((0.0, 0.0, 3.0), (4.0, 0.0, 3.0), 1.0, accel=1.0)  # 5 s


def test_the_player_adds_home_and_starts_at_its_time():
    player = TrajectoryPlayer(ramp(), HOME, t0=100.0, name="ramp")
    assert player.reference(99.0).pos == pytest.approx(
        HOME + np.array([0.0, 0.0, 3.0])
    )  # its start
    assert player.reference(100.0 + ramp().duration).pos == pytest.approx(
        HOME + np.array([4.0, 0.0, 3.0])
    )
    assert player.path_time(101.5) == pytest.approx(1.5)
    assert player.progress(99.0) == (0.0, ramp().duration)
    assert not player.finished(104.0) and player.finished(100.0 + ramp().duration)


def test_pause_holds_the_point_at_rest_and_resume_goes_on_from_it():
    player = TrajectoryPlayer(ramp(), HOME, t0=0.0)
    moving = player.reference(2.0)
    player.pause(2.0)
    held = player.reference(7.0)  # time passes, the point stays
    assert held.pos == pytest.approx(moving.pos)
    assert held.vel == pytest.approx(np.zeros(3)) and held.acc == pytest.approx(np.zeros(3))
    assert player.paused and player.progress(7.0)[0] == pytest.approx(2.0)
    player.pause(8.0)  # twice changes nothing
    assert player.progress(9.0)[0] == pytest.approx(2.0)
    player.resume(10.0)  # 8 s paused
    assert not player.paused
    assert player.reference(10.0).pos == pytest.approx(moving.pos)
    assert player.reference(11.0).pos == pytest.approx(player.trajectory.sample(3.0).pos + HOME)
    assert player.finished(10.0 + ramp().duration - 2.0)


def test_the_geofence_says_why():
    fence = Geofence(radius=10.0, height=5.0)
    assert fence.breach(np.array([6.0, 7.9, 4.9])) is None
    assert fence.breach(np.array([6.0, 8.1, 1.0])) == "10.1 m from home (geofence radius 10 m)"
    assert fence.breach(np.array([0.0, 0.0, 5.5])) == "5.5 m above home (geofence height 5 m)"
    path = np.array([[0.0, 0.0, 3.0], [9.0, 0.0, 3.0], [11.0, 0.0, 3.0], [0.0, 0.0, 9.0]])
    assert fence.first_breach(path) == (2, "11.0 m from home (geofence radius 10 m)")
    assert fence.first_breach(path[:2]) is None


class FakeClock:
    def __init__(self, lockstep: bool) -> None:
        self.lockstep = lockstep
        self.t = 0.0
        self.slept: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> float:
        self.slept.append(t)
        self.t = t
        return 0.0


class FakeStreamer:
    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.advanced: list[float] = []
        self.source = None

    def advance(self, t: float) -> None:
        self.advanced.append(t)
        self.clock.t = t

    def set_source(self, source) -> None:
        self.source = source


@pytest.mark.parametrize("lockstep", [True, False])
def test_the_time_driver_steps_by_its_tick(lockstep):
    clock = FakeClock(lockstep)
    streamer = FakeStreamer(clock)
    driver = TimeDriver(clock, streamer, 0.2)
    for _ in range(3):
        driver.step()
    steps = streamer.advanced if lockstep else clock.slept
    assert steps == pytest.approx([0.2, 0.4, 0.6])
    assert (clock.slept if lockstep else streamer.advanced) == []
    with pytest.raises(ValueError):
        TimeDriver(clock, streamer, 0.0)


class FakeLink:
    def __init__(self, mode: Px4Mode) -> None:
        self.telemetry = VehicleTelemetry(mode=mode)
        self.modes: list[Px4Mode] = []

    def set_mode(self, mode: Px4Mode) -> None:
        self.modes.append(mode)


def test_offboard_is_asked_for_only_after_the_setpoints_started():
    link, streamer = FakeLink(Px4Mode.LOITER), FakeStreamer(FakeClock(True))
    order: list[str] = []

    def lead_in(seconds: float) -> None:
        assert streamer.source is source  # streaming already
        order.append(f"led in {seconds:g} s")

    def source(t: float):  # the setpoints
        raise AssertionError("not sampled here")

    assert enter_offboard(link, streamer, source, lead_in)
    assert order == [f"led in {LEAD_IN:g} s"] and link.modes == [Px4Mode.OFFBOARD]


def test_in_offboard_already_the_new_source_just_flies():
    link, streamer = FakeLink(Px4Mode.OFFBOARD), FakeStreamer(FakeClock(True))
    assert not enter_offboard(link, streamer, lambda t: None, lambda s: pytest.fail("no wait"))
    assert link.modes == [] and streamer.source is not None
