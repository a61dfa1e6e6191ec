"""The flight core's parts on their own: the trajectory player (home offset, pause, resume,
progress), the geofence, the time driver, the offboard entry (setpoints first) and the
flight watch."""

from __future__ import annotations

import numpy as np
import pytest

from common.mavlink.px4 import Px4Mode
from groundstation.flight.driver import TimeDriver
from groundstation.flight.fence import Geofence
from groundstation.flight.offboard import LEAD_IN, enter_offboard
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.watch import REASON_AGE, Concern, FlightWatch
from groundstation.link.telemetry import StatusText, VehicleTelemetry
from groundstation.link.vehicle_link import LinkState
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


@pytest.mark.parametrize(("tick", "steps"), [(0.2, 5), (0.1, 10)])
def test_the_lead_in_passes_in_whole_ticks(tick, steps):
    # counted, not compared with the clock: 5 grants of 0.2 s whatever the float sums give
    clock = FakeClock(True)
    clock.t = 12.345
    streamer = FakeStreamer(clock)
    TimeDriver(clock, streamer, tick).pass_time(LEAD_IN)
    assert len(streamer.advanced) == steps
    assert clock.t == pytest.approx(12.345 + LEAD_IN)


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


def flying(**changes) -> VehicleTelemetry:
    """A vehicle armed in offboard, still, 3 m above HOME."""
    tel = VehicleTelemetry(mode=Px4Mode.OFFBOARD, armed=True, heartbeat_time=50.0)
    tel.pos_enu = HOME + np.array([0.0, 0.0, 3.0])
    tel.vel_enu = np.zeros(3)
    for name, value in changes.items():
        setattr(tel, name, value)
    return tel


def watch() -> FlightWatch:
    return FlightWatch(Geofence(radius=10.0, height=5.0), max_speed=2.0, home=HOME)


def test_the_watch_flies_on_while_nothing_is_wrong():
    assert watch().check(flying(), LinkState.CONNECTED) is None


@pytest.mark.parametrize(
    ("changes", "link", "concern", "reason"),
    [
        ({}, LinkState.LOST, Concern.LINK_LOST, "link lost"),
        ({"armed": False}, LinkState.CONNECTED, Concern.DISARMED, "disarmed in flight"),
        ({"mode": Px4Mode.LOITER}, LinkState.CONNECTED, Concern.LEFT_OFFBOARD, "AUTO.LOITER"),
        ({"mode": None}, LinkState.CONNECTED, Concern.LEFT_OFFBOARD, "(?: "),
        (
            {"pos_enu": HOME + np.array([10.5, 0.0, 3.0])},
            LinkState.CONNECTED,
            Concern.GEOFENCE,
            "geofence: 10.5 m from home",
        ),
        (
            {"pos_enu": HOME + np.array([0.0, 0.0, 5.5])},
            LinkState.CONNECTED,
            Concern.GEOFENCE,
            "5.5 m above home",
        ),
        (
            {"vel_enu": np.array([1.5, 1.5, 9.0])},
            LinkState.CONNECTED,
            Concern.SPEED,
            "speed 2.1 m/s over the limit (2 m/s)",
        ),
    ],
)
def test_each_concern_of_the_watch(changes, link, concern, reason):
    w = watch()
    assert w.check(flying(), LinkState.CONNECTED) is None  # seen in offboard
    verdict = w.check(flying(**changes), link)
    assert verdict is not None and verdict.concern == concern
    assert reason in verdict.reason


def test_the_first_concern_in_order_is_the_verdict():
    # lost link before the rest, a disarm before the mode, the mode before the fence
    w = watch()
    w.check(flying(), LinkState.CONNECTED)
    far = HOME + np.array([20.0, 0.0, 3.0])
    assert w.check(flying(armed=False, pos_enu=far), LinkState.LOST).concern == Concern.LINK_LOST
    bad = flying(armed=False, mode=Px4Mode.LAND, pos_enu=far)
    assert w.check(bad, LinkState.CONNECTED).concern == Concern.DISARMED
    bad = flying(mode=Px4Mode.LAND, pos_enu=far, vel_enu=np.array([5.0, 0.0, 0.0]))
    assert w.check(bad, LinkState.CONNECTED).concern == Concern.LEFT_OFFBOARD
    bad = flying(pos_enu=far, vel_enu=np.array([5.0, 0.0, 0.0]))
    assert w.check(bad, LinkState.CONNECTED).concern == Concern.GEOFENCE


def test_not_in_offboard_yet_is_the_lead_in_not_a_concern():
    w = watch()
    assert w.check(flying(mode=Px4Mode.LOITER), LinkState.CONNECTED) is None
    assert not w.seen_offboard
    assert w.check(flying(), LinkState.CONNECTED) is None
    assert w.check(flying(mode=Px4Mode.LOITER), LinkState.CONNECTED) is not None


def test_the_vehicles_reason_is_quoted_only_when_it_came_with_the_change():
    w = watch()
    w.check(flying(), LinkState.CONNECTED)
    tel = flying(mode=Px4Mode.LAND)
    tel.texts.append(StatusText(40.0, 4, "an old complaint"))  # 10 s before the heartbeat
    assert "no reason given" in w.check(tel, LinkState.CONNECTED).reason
    tel.texts.append(StatusText(50.0 - REASON_AGE + 0.1, 4, "Failsafe: offboard lost"))
    assert w.check(tel, LinkState.CONNECTED).reason == (
        "the vehicle left offboard (AUTO.LAND: Failsafe: offboard lost)"
    )
