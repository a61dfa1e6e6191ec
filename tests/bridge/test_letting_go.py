"""The bridge letting go to the R/C pilot, on the modelled serial line through the endpoint:
a stalled loop and its watchdog, a hands-off from any thread, IMU frames or LL_STATUS
replies that stop while others come, a start that fails, a release in flight and a
take-over after it, a flick of the serial switch."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from asctec.packets import CTRL_ALL, ImuCalcData, LLStatus
from bridge.safety import BridgeSafety
from bridge.server import watchdog_check
from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from sim.setpoint import local_setpoint


class _Quiet:
    """A host that does nothing: the bridge's loop has stalled."""

    def poll(self) -> None:
        pass

    def control(self) -> None:
        pass


def test_a_stalled_loop_is_let_go_by_the_watchdog(flights):
    f = flights()
    f.take_off()
    backend, period = f.backend, f.line._period_ms
    f.line.attach(_Quiet(), 40.0)
    f.line.run(0.1)
    assert not watchdog_check(backend)  # 0.1 s: not yet
    f.line.run(0.15)
    assert watchdog_check(backend)  # 0.25 s without a command: hands off
    f.line.run(0.1)
    assert f.line.llp.cmd.ctrl == 0 and not f.line.llp.serial_active  # the R/C has it
    f.line.attach(backend, 1000.0 / period)  # the loop wakes up
    f.run(0.5)
    assert not f.commander.armed and any("stalled" in t for t in f.texts)
    assert all(c.ctrl == 0 for c in f.sent[-10:])


def test_hands_off_reaches_the_llp_at_once(flights):
    f = flights()
    f.take_off()
    f.backend.hands_off("the bridge is stopping")  # what close() sends, from any thread
    f.line.attach(_Quiet(), 40.0)
    f.line.run(0.05)
    assert f.line.llp.cmd.ctrl == 0


def test_imu_frames_stopping_while_others_come_lets_go(flights):
    f = flights()
    f.take_off()
    llp = f.line.llp
    poll = llp.poll
    llp.poll = lambda mask: poll(mask & ~ImuCalcData.REQUEST)  # type: ignore[method-assign]
    assert f.run(1.0, lambda: not f.commander.armed)
    assert not f.backend.link.lost  # the link is up: GPS and status frames still come
    assert any("no IMU_CALCDATA" in t for t in f.texts)


def test_a_start_that_fails_leaves_no_take_off_pending(flights):
    # arm, then NAV_TAKEOFF (a ground station's order); the motors do not start and the
    # bridge gives up: a plain arm later (someone checking the motors) must not climb
    f = flights()
    f.ready()
    f.line.llp.config.gesture = "toggle-positive"  # this start gesture does nothing
    c = f.commander
    assert c.arm(f.ep.state).ok and c.takeoff(f.ep.state).ok
    assert f.run(8, lambda: not c.armed)
    assert c.mode != Px4Mode.TAKEOFF, c.mode
    f.line.llp.config.gesture = "sdk"
    assert c.arm(f.ep.state).ok
    f.run(6)
    assert f.height() < 0.3


def test_a_vehicle_let_go_to_its_pilot_in_flight_is_reported_in_the_air(flights):
    # disarmed here, but flying: "on the ground" would let a ground station quit unasked
    f = flights()
    f.take_off()
    f.line.llp.config.serial_switch = False
    assert f.run(3, lambda: not f.commander.armed)
    assert f.ep.state.pilot and f.height() > 2.0
    assert f.commander.landed_state(f.ep.state) == LandedState.IN_AIR


def test_a_take_over_after_a_release_in_offboard_holds_where_it_is(flights):
    # the pilot takes the vehicle (serial switch off) while a ground station streams
    # setpoints; the stream moves on; a take-over must hold, not fly to the stream
    f = flights(safety=BridgeSafety(unchecked=True, allow_takeover=True))
    f.take_off()
    home = f.commander.home_enu.copy()
    target = [np.array([0.0, 0.0, 2.5])]
    tick = f.ep.tick

    def streaming(flush: bool = True) -> None:
        f.commander.offboard_input(local_setpoint(pos=target[0], yaw=0.0), f.ep.state.time)
        tick(flush)

    f.ep.tick = streaming  # type: ignore[method-assign]
    f.run(1)
    assert f.commander.set_mode(Px4Mode.OFFBOARD, f.ep.state).ok
    f.run(2)
    f.line.llp.config.serial_switch = False
    assert f.run(3, lambda: not f.commander.armed)
    target[0] = np.array([8.0, 0.0, 2.5])
    f.line.llp.config.serial_switch = True
    f.run(3)
    start = f.line.truth_xy().copy()
    assert f.commander.arm(f.ep.state, force=True).ok
    f.run(6)
    assert f.commander.mode == Px4Mode.LOITER
    assert math.hypot(*(f.line.truth_xy() - start)[:2]) < 1.0
    assert np.array_equal(f.commander.home_enu, home)  # home stays where the flight began


def test_lost_status_replies_are_asked_for_again_not_let_go(flights):
    # a third of the LL_STATUS replies lost (a noisy radio): at 2 Hz with no poll again,
    # three lost in a row would leave it stale and hand the flying vehicle to the R/C
    f = flights()
    f.take_off()
    rng = random.Random(1)
    llp = f.line.llp
    poll = llp.poll
    llp.poll = lambda mask: poll(mask & ~LLStatus.REQUEST if rng.random() < 0.3 else mask)  # type: ignore[method-assign]
    assert not f.run(60, lambda: not f.commander.armed), f.texts
    assert f.backend.commanding


def test_an_ll_status_gap_in_flight_is_not_a_landing(flights):
    f = flights()
    f.take_off()
    llp = f.line.llp
    poll = llp.poll
    llp.poll = lambda mask: poll(mask & ~LLStatus.REQUEST)  # type: ignore[method-assign]
    f.run(2.0)
    assert not any("Landing detected" in t for t in f.texts)
    assert any("no LL_STATUS" in t for t in f.texts)  # let go to the R/C, said so
    assert f.line.vehicle.armed and f.height() > 2.0


@pytest.mark.parametrize("phase", [0.0, 0.025, 0.05])
@pytest.mark.parametrize("off", [0.1, 0.2, 0.4])
def test_a_flick_of_the_serial_switch_lets_go_for_good(flights, off, phase):
    # the pilot flicks the switch off and on again: the LLP obeys the bridge again at once,
    # but the bridge must have seen it and let go (a new arm, not the old flight, goes on)
    f = flights()
    f.take_off()
    f.run(phase)
    f.line.llp.config.serial_switch = False
    f.run(off)
    f.line.llp.config.serial_switch = True
    f.sent.clear()
    f.run(2)
    assert not f.commander.armed and f.commander.released, f.texts
    assert any("Released to the R/C pilot" in t and "serial switch off" in t for t in f.texts)
    assert not any(c.ctrl == CTRL_ALL for c in f.sent[-40:])  # hands off after the flick


def _downlink_gap(f, seconds: float) -> None:
    """A radio dropout of the downlink: the bridge hears nothing and lets go."""
    receive = f.line.link.receive
    f.line.link.receive = lambda chunk: None
    f.run(seconds)
    f.line.link.receive = receive


def test_released_in_the_air_with_the_throttle_low_the_vehicle_drops(flights):
    # GIVEN a pilot who left the throttle low and reacts after 0.7 s
    # WHEN a 0.6 s dropout makes the bridge let go at 2.5 m
    # THEN it falls for the pilot's reaction time: the checklist's throttle at hover, at 1 m
    f = flights(rc_throttle="low", rc_reaction=0.7)
    f.take_off()
    before = f.height()
    _downlink_gap(f, 0.6)
    heights = []
    for _ in range(20):
        f.run(0.1)
        heights.append(f.height())
    assert not f.commander.armed and f.commander.released, f.texts
    assert before - min(heights) > 1.5, (before, min(heights))


def test_released_in_the_air_at_hover_throttle_a_pilot_who_reacts_holds_it(flights):
    # GIVEN a pilot with the throttle at hover who reacts after 0.7 s, in attitude mode
    # WHEN the bridge lets go at 2.5 m
    # THEN the height holds within 0.5 m, and the wind carries it less than 2 m
    f = flights(rc_throttle="hover", rc_reaction=0.7)
    f.take_off()
    before, start = f.height(), f.line.truth_xy()[:2].copy()
    _downlink_gap(f, 0.6)
    heights, drift = [], []
    for _ in range(50):
        f.run(0.1)
        heights.append(f.height())
        drift.append(float(np.hypot(*(f.line.truth_xy()[:2] - start))))
    assert f.commander.released, f.texts
    assert max(abs(h - before) for h in heights) < 0.5 and max(drift) < 2.0, (heights, drift)


def test_released_on_the_ground_with_the_throttle_low_the_vehicle_stays(flights):
    # GIVEN the motors idling on the ground and the pilot's throttle low, as the checklist
    #   has it until 1 m
    # WHEN the bridge lets go (the pilot flicks the serial switch off)
    # THEN the vehicle stays on the ground
    f = flights(rc_throttle="low", rc_reaction=0.7)
    f.ready()
    assert f.commander.arm(f.ep.state).ok
    assert f.run(3, lambda: f.ep.state.armed)
    f.line.llp.config.serial_switch = False
    f.run(5)
    assert f.commander.released and f.height() < 0.05, f.texts
