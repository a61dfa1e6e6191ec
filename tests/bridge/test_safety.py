"""The bridge's first-flight hazards of flying, each flown on the modelled serial line against
an emulated vehicle that differs from what the bridge assumes, through the same endpoint and
commander a ground station talks to: motors the R/C started, another hover thrust, the GPS
fix lost or jumping, the serial switch and the flight mode, and the smaller ones (tilt
limits, a height zeroed at motor start). Letting go is `test_letting_go.py`'s, the motor
gesture `test_motor_gesture.py`'s."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from asctec.packets import CTRL_ALL
from asctec.units import G
from bridge.hover import BOUNDS, CLIMB, FLYING_G, PINNED, UNDER_HOVER
from bridge.safety import BridgeSafety
from common.mavlink.px4 import Px4Mode
from common.param_schema import to_record
from sim.control.cascade import CTRL_DTYPE, cascade_update
from sim.estimator import EST_DTYPE
from sim.gains import CommanderParams
from sim.params import SimParams
from sim.rotation import quat_from_euler
from sim.setpoint import attitude_setpoint
from tests.bridge.bridge_line import HOME
from tests.bridge.scripted_check import props_off_check

# -- 1. motors the R/C started -----------------------------------------------------------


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


# -- 2. the hover thrust -----------------------------------------------------------------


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


# -- 3. the GPS fix lost or jumping ------------------------------------------------------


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


# -- 4. what flightMode says -------------------------------------------------------------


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


# -- 5. the smaller ones -----------------------------------------------------------------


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


# -- 6. what only the props-off check can see: the accelerometer, the stick scale --------


@pytest.mark.parametrize(
    "config",
    [
        {"acc_scale": 0.1},
        {"acc_flip": "z"},
        {"acc_scale": 0.5},  # what pins the estimate at 0.60 in flight (below)
        {"acc_scale": 0.67, "thrust_scale": 1.5},  # what climbs on less than hover (below)
    ],
    ids=["mg", "z-sign", "half", "two-thirds"],
)
def test_an_accelerometer_not_reading_1_g_up_refuses_the_arm(flights, config):
    f = flights(**config)
    f.ready()
    assert not f.commander.arm(f.ep.state).ok or not f.run(3, lambda: f.ep.state.armed)
    assert "the accelerometer reads" in (f.backend.arm_problem() or ""), f.texts
    assert not f.line.vehicle.armed  # the motors never started


def test_a_thrust_estimate_left_at_its_bound_by_a_flight_refuses_the_next_arm(flights):
    # GIVEN a flight let go because its thrust estimate sat at its bound (1.7x thrust per
    #   count: it learned 1.60), the pilot flying it
    # WHEN the operator asks to arm again
    # THEN the arm is refused, naming the bound (in the air it would let go again in 3 s);
    #   the estimate is kept across flights, so this holds once the pilot has landed too
    f = flights()
    f.take_off()
    assert f.backend.arm_problem() is None or "bound" not in f.backend.arm_problem()
    f.line.llp.config.thrust_scale = 1.7
    f.run(20, lambda: not f.commander.armed)
    assert f.commander.released and f.backend.ratio == 1.6, f.texts
    assert "thrust per count at its bound 1.60" in (f.backend.arm_problem() or ""), f.texts
    assert not f.commander.arm(f.ep.state).ok


def test_an_accelerometer_gone_wrong_in_flight_lets_go_before_the_vehicle_climbs_away(flights):
    f = flights()
    f.take_off()
    f.line.llp.config.acc_scale = 0.1  # read as 1/1000 g from here: the estimate falls to 0.6
    f.run(15, lambda: not f.commander.armed)
    assert f.commander.released, f.texts
    assert any(re.search(r"accelerometer reads 0\.1\d g along the thrust", t) for t in f.texts)
    f.run(5)  # the pilot holds where the bridge let go
    assert f.height() < 2.5 + 1.0  # no climb away (24 m in 20 s when the bridge flew on)


def _fly_until_released(f, seconds: float) -> list[tuple[float, float, float, float, float]]:
    """Fly serial cycle by serial cycle until the bridge lets go: each cycle's (time,
    thrust estimate, thrust counts sent, estimated climb [m/s], accelerometer along the
    thrust [g]) while it commands."""
    period = f.line._period_ms * 1e-3
    b, seen = f.backend, []
    for _ in range(round(seconds / period)):
        if not b.commanding:
            break
        est = b.estimator
        along = float(est.specific_force[2]) / G
        seen.append((b.time, b.ratio, b.last_command.thrust, float(est.vel[2]), along))
        f.run(period)
    return seen


def _streak_start(seen, condition) -> float:
    """When the last unbroken run of cycles meeting `condition` began."""
    start = math.nan
    for row in seen:
        if not condition(row):
            start = math.nan
        elif math.isnan(start):
            start = row[0]
    return start


@pytest.mark.parametrize(
    ("config", "bound"),
    [({"acc_scale": 0.5}, BOUNDS[0]), ({"thrust_scale": 1.7}, BOUNDS[1])],
    ids=["acc-half-0.60", "thrust-1.7-1.60"],
)
def test_a_thrust_estimate_held_at_its_bound_in_flight_lets_go_to_the_pilot(flights, config, bound):
    # GIVEN a hover at 2.5 m, then a vehicle the estimate cannot follow within its bounds:
    #   an accelerometer read at half its scale (0.5 g along the thrust: plausible, so the
    #   accelerometer-range trigger stays quiet; the estimate falls to 0.60 and the vehicle
    #   climbs), or 1.7 times the thrust per count (the estimate rises to 1.60)
    # WHEN the estimate has stayed at its bound for PINNED (3) s
    # THEN the bridge lets go to the pilot then, not before, and says why in a STATUSTEXT
    f = flights()
    f.take_off()
    for key, value in config.items():
        setattr(f.line.llp.config, key, value)
    seen = _fly_until_released(f, 20)
    released = f.backend.time
    assert not f.backend.commanding, f"never let go: the estimate {f.backend.ratio:.2f}"
    pinned = _streak_start(seen, lambda row: row[1] == bound)
    assert not math.isnan(pinned), "the estimate never reached its bound"
    assert PINNED - 0.05 <= released - pinned <= PINNED + 0.1, (pinned, released)
    assert all(FLYING_G[0] <= row[4] <= FLYING_G[1] for row in seen)  # not the range trigger
    f.run(0.5)
    assert not f.commander.armed and f.commander.released, f.texts
    text = (
        f"Released to the R/C pilot: thrust per count held at its bound {bound:.2f} "
        f"for {PINNED:g} s"
    )
    assert any(t.startswith(text) for t in f.texts), f.texts
    assert all(c.ctrl == 0 for c in f.sent[-10:])  # hands off: the R/C has it


def test_a_climb_on_less_than_the_hover_thrust_lets_go_to_the_pilot(flights):
    # GIVEN a hover at 2.5 m, then a vehicle with 1.5 times the thrust per count whose
    #   accelerometer reads two thirds of its scale: the estimate stays near 1 (neither at a
    #   bound nor implausible) and the vehicle climbs at about 0.85 m/s on two thirds of the
    #   hover thrust
    # WHEN it has climbed faster than CLIMB on less than UNDER_HOVER of the hover for PINNED s
    # THEN the bridge lets go to the pilot then, not before, and says so in a STATUSTEXT
    f = flights()
    f.take_off()
    f.line.llp.config.thrust_scale = 1.5
    f.line.llp.config.acc_scale = 0.67
    hover = f.backend.loops.hover_counts()
    seen = _fly_until_released(f, 20)
    released = f.backend.time
    assert not f.backend.commanding, "never let go"
    assert all(BOUNDS[0] < row[1] < BOUNDS[1] for row in seen)  # not the estimate's bound
    assert all(FLYING_G[0] <= row[4] <= FLYING_G[1] for row in seen)  # nor the range's
    climbing = _streak_start(seen, lambda row: row[3] > CLIMB and row[2] < UNDER_HOVER * hover)
    assert not math.isnan(climbing), "it never climbed on less than the hover thrust"
    assert PINNED - 0.05 <= released - climbing <= PINNED + 0.1, (climbing, released)
    f.run(0.5)
    assert not f.commander.armed and f.commander.released, f.texts
    assert any(
        re.match(r"Released to the R/C pilot: climbing at \d\.\d m/s on less than the hover", t)
        for t in f.texts
    ), f.texts
    assert all(c.ctrl == 0 for c in f.sent[-10:])


def test_a_vehicle_with_another_tilt_per_stick_count_holds_on_the_one_measured(flights):
    check = props_off_check(stick_scale=1.5)
    assert check.problem() is None and check.vehicle.stick_scale == pytest.approx(1.5, rel=0.02)
    f = flights(safety=BridgeSafety(check), stick_scale=1.5)
    f.take_off()
    tilts = []
    for _ in range(200):  # a 20 s hold in the default wind
        f.run(0.1)
        tilts.append(f.tilt_deg())
    assert f.commander.armed and max(tilts) < 15.0, max(tilts)  # 34 deg at the limit unscaled
