"""The bridge's first-flight hazards, each flown on the modelled serial line against an
emulated vehicle that differs from what the bridge assumes, through the same endpoint and
commander a ground station talks to: motors the R/C started, another hover thrust, the GPS
fix lost or jumping, the serial switch and the flight mode, letting go on every exit, the
motor gesture's lagging flags, and the smaller ones (tilt limits, the yaw clamp, IMU frames
stopping, a height zeroed at motor start)."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import pytest

from asctec.packets import ACK_DESCRIPTOR, CTRL_ALL, ImuCalcData, LLStatus
from autopilot.endpoint import Px4Endpoint
from bridge.check_file import CheckFile, StepResult, VehicleCheck
from bridge.safety import BridgeSafety
from bridge.server import watchdog_check
from bridge.sticks import LOW_THRUST, YAW_LIMIT_LOW
from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from common.param_schema import to_record
from sim.control.cascade import CTRL_DTYPE, cascade_update
from sim.estimator import EST_DTYPE
from sim.gains import CommanderParams
from sim.params import SimParams
from sim.rotation import quat_from_euler
from sim.setpoint import attitude_setpoint, local_setpoint
from tests.bridge.bridge_line import HOME, ModelledLine


class Flight:
    """An emulated vehicle, the bridge on a modelled line, and the endpoint's commander on
    top, ticked every serial cycle; STATUSTEXTs collected in `texts`."""

    def __init__(
        self,
        safety: BridgeSafety | None = None,
        params: SimParams | None = None,
        **config: object,
    ) -> None:
        self.line = ModelledLine(params=params, safety=safety, **config)
        self.backend = self.line.backend
        self.ep = Px4Endpoint(self.backend, [], origin=HOME)
        self.texts: list[str] = []
        self.ep.statustext = lambda severity, text: self.texts.append(text)  # type: ignore[method-assign]
        self.sent: list = []

    @property
    def commander(self):
        return self.ep.commander

    def run(self, seconds: float, until=None) -> bool:
        def tick(_: float) -> None:
            self.ep.tick()
            self.texts += [text for _, text in self.backend.take_notices()]  # as the server
            self.sent.append(self.backend.last_command)

        return self.line.run(seconds, until, each=tick)

    def height(self) -> float:
        return float(self.line.vehicle.truth().pos_W[2])

    def tilt_deg(self) -> float:
        r, p, _ = self.line.vehicle.estimate["euler"]
        return math.degrees(math.acos(math.cos(r) * math.cos(p)))

    def ready(self) -> None:
        assert self.run(10, lambda: self.ep.state.estimator_ok), "no estimate"

    def take_off(self, height: float = 2.5) -> None:
        self.ready()
        c = self.commander
        assert c.arm(self.ep.state).ok, self.texts
        assert self.run(3, lambda: self.ep.state.armed), "the motors did not start"
        assert c.takeoff(self.ep.state).ok
        assert self.run(15, lambda: self.height() > height - 0.2), "no climb"
        self.run(2)

    def close(self) -> None:
        self.line.close()


@pytest.fixture
def flights():
    made: list[Flight] = []

    def make(**kwargs) -> Flight:
        made.append(Flight(**kwargs))
        return made[-1]

    yield make
    for f in made:
        f.close()


# -- 1. motors the R/C started --------------------------------------------------------------


def test_arming_over_motors_the_pilot_started_is_refused_and_the_pilot_keeps_them(flights):
    f = flights(rc_takeoff=2.0)
    assert f.run(10, lambda: f.height() > 1.9 and f.ep.state.estimator_ok)
    st = f.ep.state
    assert st.armed and not st.landed and st.pilot  # the pilot's motors: not "landed"
    assert not f.commander.arm(st).ok  # a normal arm: "not landed"
    assert "Arming denied: not landed" in f.commander.events[-1].text
    f.commander.arm(st, force=True)  # forced, but the bridge may not take over
    f.run(3)
    assert not f.commander.armed and any("--allow-takeover" in t for t in f.texts)
    assert all(c.ctrl == 0 for c in f.sent)  # never commanded: no thrust 0 in the air
    assert f.height() > 1.8


def test_a_take_over_holds_the_height_ramping_from_the_pilots_throttle(flights):
    f = flights(safety=BridgeSafety(unchecked=True, allow_takeover=True), rc_takeoff=2.0)
    assert f.run(10, lambda: f.height() > 1.9 and f.ep.state.estimator_ok)
    f.run(3)  # the bridge listens: RC_DATA, the thrust per count
    f.sent.clear()
    assert f.commander.arm(f.ep.state, force=True).ok
    heights = []
    for _ in range(6 * 40):
        f.run(0.025)
        heights.append(f.height())
    commanded = [c for c in f.sent if c.ctrl == CTRL_ALL]
    assert commanded, f.texts
    pilot = 0.31 * 4095
    assert commanded[0].thrust == pytest.approx(pilot, rel=0.1)  # from the pilot's throttle
    assert min(heights) > 1.7 and max(heights) < 2.3
    assert f.commander.armed and f.commander.mode == Px4Mode.POSCTL


def test_a_bridge_restarted_in_flight_knows_the_height_above_the_ground(flights):
    f = flights(rc_takeoff=2.0)
    assert f.run(10, lambda: f.height() > 1.9 and f.ep.state.estimator_ok)
    assert f.ep.state.pos_enu[2] == pytest.approx(f.height(), abs=0.2)  # not zero


# -- 2. the hover thrust ----------------------------------------------------------------------


@pytest.mark.parametrize("thrust_scale", [0.88, 1.14])
def test_another_hover_thrust_holds_a_low_hover_without_landing_in_the_air(flights, thrust_scale):
    f = flights(thrust_scale=thrust_scale)
    f.take_off()
    c = f.commander
    assert c.reposition(f.ep.state, math.nan, math.nan, HOME[2] + 0.4).ok
    f.run(6)
    low = []
    for _ in range(10 * 4):  # 10 s at 0.4 m: the model's hover thrust would land it
        f.run(0.25)
        low.append(f.height())
        assert not f.ep.state.landed and c.armed, f"declared landed at {f.height():.2f} m"
    assert min(low) > 0.2 and max(low) < 0.7
    assert f.backend.ratio == pytest.approx(thrust_scale, rel=0.04)


# -- 3. the GPS fix lost or jumping -----------------------------------------------------------


def test_a_lost_fix_levels_the_vehicle_holds_its_height_then_lands(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.gps_fault = "lost"
    assert f.run(2, lambda: f.commander.failsafe.active is not None), f.texts
    assert any("position estimate lost, holding level" in t for t in f.texts)
    tilts, heights = [], []
    for _ in range(4 * 10):
        f.run(0.1)
        tilts.append(f.tilt_deg())
        heights.append(f.height())
    assert max(tilts) < 5.0  # level, not the 17-21 degrees of a frozen estimate
    assert min(heights) > 2.0
    assert f.run(30, lambda: not f.commander.armed), "no landing"
    assert any("still no position, landing" in t for t in f.texts)
    assert f.height() < 0.2


def calm() -> SimParams:
    """No wind: a level vehicle stays where it is (in wind it drifts with it, as PX4's
    altitude mode does)."""
    p = SimParams()
    return dataclasses.replace(p, environment=dataclasses.replace(p.environment, wind=False))


def test_a_jumping_fix_is_rejected_and_does_not_dash(flights):
    f = flights(params=calm())
    f.take_off()
    f.line.llp.config.gps_fault = "jump"
    speeds = []
    for _ in range(3 * 10):
        f.run(0.1)
        speeds.append(float(np.hypot(*f.line.vehicle.truth().vel_W[:2])))
    assert max(speeds) < 0.3  # a 15 m jump followed would dash at the speed limit
    assert f.backend.estimator.rejected > 5 and f.commander.failsafe.active is not None


def test_position_loss_can_hand_over_to_the_pilot(flights):
    params = SimParams(commander=CommanderParams(position_loss_action=2))
    f = flights(params=params)
    f.take_off()
    f.line.llp.config.gps_fault = "lost"
    assert f.run(2, lambda: not f.commander.armed)
    assert any("Released to the R/C pilot: position estimate lost" in t for t in f.texts)
    f.sent.clear()
    f.run(2)
    assert all(c.ctrl == 0 for c in f.sent) and f.height() > 2.0  # the pilot holds it


# -- 4. what flightMode says ------------------------------------------------------------------


def test_the_serial_switch_off_in_flight_releases_and_rearming_is_needed(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.serial_switch = False
    assert f.run(1.5, lambda: not f.commander.armed), "not released"
    assert any("Released to the R/C pilot: R/C serial switch off" in t for t in f.texts)
    assert any("LLP: acc, serial switch off" in t for t in f.texts)
    f.line.llp.config.serial_switch = True  # back on: nothing happens until a new arm
    f.sent.clear()
    f.run(2)
    assert all(c.ctrl == 0 for c in f.sent)
    assert f.ep.state.pilot and not f.ep.state.landed


@pytest.mark.parametrize(
    ("config", "why"),
    [
        ({"flight_mode": "gps"}, "LLP in GPS mode: the bridge commands acc mode"),
        ({"rc_link": False}, "LLP in emergency: R/C link lost"),
        ({"serial_switch": False}, "R/C serial switch off"),
    ],
)
def test_arming_needs_acc_mode_with_the_serial_switch_on(flights, config, why):
    f = flights(**config)
    assert f.run(10, lambda: f.backend.estimator.initialized)
    f.run(1)
    st = f.ep.state
    assert st.vehicle_problem == why
    health = f.ep.telemetry.sys_status(st)
    rc_bit = 1 << 16  # MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert health.onboard_control_sensors_present & rc_bit
    assert bool(health.onboard_control_sensors_health & rc_bit) == ("rc_link" not in config)
    assert not f.commander.arm(st).ok and why in f.commander.events[-1].text
    f.commander.arm(st, force=True)  # forced: the bridge refuses as well
    f.run(1)
    assert not f.commander.armed and not f.ep.state.armed


def test_the_gps_mode_switch_in_flight_releases(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.flight_mode = "gps"
    assert f.run(1.5, lambda: not f.commander.armed)
    assert any("GPS mode" in t for t in f.texts)


# -- 5. letting go ----------------------------------------------------------------------------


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
    # a third of the LL_STATUS replies lost (a noisy radio): polled at 2 Hz and never again,
    # three lost in a row left it stale and handed the flying vehicle to the R/C
    f = flights()
    f.take_off()
    rng = random.Random(1)
    llp = f.line.llp
    poll = llp.poll
    llp.poll = lambda mask: poll(mask & ~LLStatus.REQUEST if rng.random() < 0.3 else mask)  # type: ignore[method-assign]
    assert not f.run(60, lambda: not f.commander.armed), f.texts
    assert f.backend.commanding


# -- 6. the motor gesture ---------------------------------------------------------------------


def check_with(**found: object) -> CheckFile:
    """A passed props-off check of the emulated vehicle, with `found` measured."""
    seen = {"ack_code": ACK_DESCRIPTOR, "flight_mode_on": 0x21, "flight_mode_off": 0x01}
    return CheckFile(VehicleCheck(**(seen | found)), [StepResult("all", True, "")])


def test_motors_that_start_after_the_start_was_given_up_are_stopped(flights):
    f = flights(status_lag=3.0)  # the flag lags more than the bridge was told
    f.ready()
    f.commander.arm(f.ep.state)
    assert f.run(3, lambda: not f.commander.armed), "the start was not given up"
    assert any("did not start" in t for t in f.texts)
    assert f.line.vehicle.armed  # they did start, late
    assert f.run(6, lambda: not f.line.vehicle.armed), "motors left running, disarmed"
    assert any("started late" in t for t in f.texts)
    f.run(4)
    assert not f.line.vehicle.armed


def test_a_kill_with_a_toggle_gesture_and_a_lagging_flag_does_not_restart(flights):
    check = check_with(gesture="toggle-negative", status_lag=3.0)
    f = flights(safety=BridgeSafety(check), gesture="toggle-negative", status_lag=2.2)
    f.ready()
    assert f.commander.arm(f.ep.state).ok, f.texts
    assert f.run(6, lambda: f.ep.state.armed)
    f.commander.takeoff(f.ep.state)
    assert f.run(15, lambda: f.height() > 2.0)
    f.backend.disarm()  # a kill
    f.commander.disarm(f.ep.state, force=True)
    motors = []
    for _ in range(8 * 10):
        f.run(0.1)
        motors.append(bool(f.line.vehicle.armed))
    first_off = motors.index(False)
    assert first_off < 5 and not any(motors[first_off:])  # off, and never on again


def test_the_yaw_stick_stays_far_from_the_gesture_at_low_thrust(flights):
    f = flights()
    f.take_off()
    b = f.backend
    c = b.loops.ctrl[0]
    c["thrust"] = 0.02 * b.loops.u1_max  # a thrust near the gesture's minimum
    c["att_sp"][2] = b.estimator.euler[2] + 1.5  # and a large heading error
    cmd = b._sticks(0.025)
    assert cmd.thrust < LOW_THRUST and abs(cmd.yaw) <= YAW_LIMIT_LOW
    c["thrust"] = 0.5 * b.loops.u1_max
    cmd = b._sticks(0.025)
    ymax = b.params.controller.yaw_rate_max_deg
    assert abs(cmd.yaw) <= round(ymax * 1000 / 120.0) + 1  # capped at MPC_YAWRAUTO_MAX


# -- 7. the smaller ones ----------------------------------------------------------------------


def test_an_attitude_setpoint_is_held_to_the_combined_tilt_limit():
    params = SimParams()
    c, e = np.zeros(1, CTRL_DTYPE)[0], np.zeros(1, EST_DTYPE)[0]
    e["q"] = quat_from_euler(0.0, 0.0, 0.0)
    c["armed"] = 1.0
    cg = to_record(params.controller).view(np.ndarray)[0]
    vp = to_record(params.vehicle).view(np.ndarray)[0]
    sp = attitude_setpoint(quat_from_euler(math.radians(40), math.radians(30), 0.0), 0.5)[0]
    cascade_update(c, sp, e, cg, vp, params.environment.gravity, 0.001)
    r, p = c["att_sp"][:2]
    tilt = math.degrees(math.acos(math.cos(r) * math.cos(p)))
    assert tilt == pytest.approx(params.controller.tilt_max_deg, abs=1.0)
    assert r / p == pytest.approx(math.radians(40) / math.radians(30), rel=0.05)


def test_a_height_zeroed_at_motor_start_keeps_the_flight_and_the_landing(flights):
    f = flights(rezero_height=True, baro_drift=0.8)  # read 0.8 m high until the start
    f.ready()
    before = float(f.ep.state.pos_enu[2])
    f.commander.arm(f.ep.state)
    assert f.run(3, lambda: f.ep.state.armed)
    f.run(0.5)
    assert float(f.ep.state.pos_enu[2]) == pytest.approx(before, abs=0.1)  # no jump
    f.commander.takeoff(f.ep.state)
    assert f.run(15, lambda: f.height() > 2.3)
    f.run(3)
    assert f.height() == pytest.approx(2.5, abs=0.25)  # 2.5 m above the ground, truly
    f.commander.land(f.ep.state)
    assert f.run(20, lambda: not f.commander.armed), "the landing was not detected"
    assert f.height() < 0.1


# -- found in review: what a real link and a real baro do -----------------------------------


def test_a_kill_that_could_not_reach_the_llp_is_never_sent_later(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.serial_switch = False  # the pilot takes over as the operator kills
    f.backend.disarm()
    f.commander.disarm(f.ep.state, force=True)
    f.run(5)  # the pilot flies
    assert any("kill not carried out" in t for t in f.texts)
    f.line.llp.config.serial_switch = True  # back on: the kill must not fire now
    f.run(5)
    assert f.line.vehicle.armed and f.height() > 2.0


def test_a_disarm_right_after_the_arm_stops_motors_whose_flag_lags(flights):
    f = flights(status_lag=0.5)
    f.ready()
    f.commander.arm(f.ep.state)
    f.run(0.6)  # the motors turn; LL_STATUS does not say so yet
    assert f.line.vehicle.armed
    f.backend.disarm()
    f.commander.disarm(f.ep.state)
    assert f.run(8, lambda: not f.line.vehicle.armed), "the motors kept running, disarmed"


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


def test_one_multipath_fix_is_not_a_lost_position(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.gps_fault = "jump"
    f.run(0.5)  # two or three fixes 15 m off
    f.line.llp.config.gps_fault = ""
    f.run(3)
    assert f.backend.estimator.rejected >= 1
    assert not any("position estimate lost" in t for t in f.texts), f.texts
    assert f.commander.failsafe.active is None and f.commander.mode == Px4Mode.LOITER


def test_a_drifting_baro_does_not_keep_a_landed_vehicle_flying(flights):
    f = flights()
    f.take_off()
    llp = f.line.llp
    for _ in range(100):  # the height reads 0.5 m more over 10 s
        llp._height_zero -= 0.005
        f.run(0.1)
    f.commander.land(f.ep.state)
    assert f.run(30, lambda: not f.commander.armed), "never landed: the baro drifted"
    assert f.height() < 0.1 and 0.9 < f.backend.ratio < 1.1  # nothing learned on the ground
