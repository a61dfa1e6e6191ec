"""The motor gesture on the modelled serial line through the endpoint: a start given up
whose motors start late, a kill with a toggling gesture and a lagging flag, a kill that
could not reach the LLP, a disarm right after the arm, and the yaw stick kept far from the
gesture at low thrust."""

from __future__ import annotations

from asctec.packets import ACK_DESCRIPTOR
from bridge.check_file import CheckFile, StepResult, VehicleCheck
from bridge.safety import BridgeSafety
from bridge.sticks import LOW_THRUST, YAW_LIMIT_LOW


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
