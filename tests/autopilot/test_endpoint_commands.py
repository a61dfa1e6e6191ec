"""The endpoint's commands, by a raw pymavlink client in lockstep: arming and its checks,
take-off, landing, return, reposition, and the refusals, acknowledged and said."""

import math

import pytest

from common.mavlink.px4 import Px4Mode
from sim.gains import CommanderParams
from sim.params import SimParams
from tests.autopilot.endpoint_harness import (
    ACCEPTED,
    DENIED,
    NAN7,
    REJECTED,
    UNSUPPORTED,
    M,
    mode_of,
    start,
    statustexts,
    take_off,
)
from tests.sim.conftest import NO_WIND


def test_arm_and_disarm_on_the_ground(sim):
    _, c = sim
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # again: fine
    c.run(1.1)
    assert c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED
    c.run(1.1)
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_disarm_in_flight_is_denied_unless_forced(sim):
    _, c = sim
    take_off(c, 3.0)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == DENIED
    c.run(0.1)
    assert any("not landed" in t for t in statustexts(c))
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == ACCEPTED
    c.run(3.0)
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert c.last("LOCAL_POSITION_NED").z > -0.5  # it fell: a kill


def test_arming_checks_refuse_with_a_reason():
    params = SimParams(
        environment=NO_WIND, commander=CommanderParams(battery_critical=0.95, battery_warn=0.96)
    )
    vehicle, c = start(params.replace(battery=params.battery.__class__(initial_charge=0.5)))
    try:
        c.run(2.0)
        ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == REJECTED
        c.run(0.1)
        assert any(t.startswith("Arming denied: battery") for t in statustexts(c))
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == ACCEPTED
    finally:
        c.close()
        vehicle.stop()


def test_takeoff_while_disarmed_is_accepted_and_climbs_on_arming(sim):
    # QGroundControl's order: NAV_TAKEOFF first, then arm
    _, c = sim
    ack = c.command(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, math.nan, math.nan, math.nan, 5.0 + 2.5)
    assert ack.result == ACCEPTED
    c.run(1.1)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.TAKEOFF
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    c.run(1.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_TAKEOFF
    c.run(6.0)
    assert -c.last("LOCAL_POSITION_NED").z == pytest.approx(2.5, abs=0.3)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.LOITER


def test_land_then_auto_disarm(sim):
    _, c = sim
    take_off(c, 2.5)
    assert c.command(M.MAV_CMD_NAV_LAND, *NAN7).result == ACCEPTED
    c.run(1.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_LANDING
    c.run(9.0)
    assert c.last("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert not c.last("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert any("Disarmed: landed" in t for t in statustexts(c))


def test_return_to_launch(sim):
    _, c = sim
    take_off(c, 2.5)
    for _ in range(40):  # fly 6 m north in offboard, then return
        c.position_target(6.0, 0.0, -3.0)
        c.run(0.1)
        if _ == 3:
            assert c.set_mode(6).result == ACCEPTED
    assert c.last("LOCAL_POSITION_NED").x > 4.0
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ACCEPTED
    c.run(1.0)
    assert mode_of(c.last("HEARTBEAT")) == Px4Mode.RTL
    c.run(40.0)
    lp = c.last("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 0.6 and lp.z > -0.3


def test_refused_commands(sim):
    _, c = sim
    assert c.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == REJECTED  # not armed
    assert c.set_mode(6).result == REJECTED  # offboard, no setpoints
    c.run(0.1)
    assert "Switching to Offboard is currently not available" in statustexts(c)
    assert c.set_mode(1).result == REJECTED  # manual: no R/C
    assert c.set_mode(4, 4).result == REJECTED  # mission: none
    assert c.command(M.MAV_CMD_DO_SET_MODE, 0, 3, 0).result == DENIED  # no custom-mode flag
    assert c.set_mode(99).result == DENIED  # no such mode
    assert c.command(M.MAV_CMD_DO_SET_HOME, 1).result == UNSUPPORTED
    assert c.command(12345).result == UNSUPPORTED


def test_commands_come_as_command_int_too(sim):
    _, c = sim
    ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, use_int=True)
    assert ack.result == ACCEPTED and ack.get_srcComponent() == 1


def test_reposition_flies_to_a_geodetic_point(sim):
    _, c = sim
    take_off(c, 3.0)
    lat = 31.0252 + 5.0 / 111_000  # 5 m north of home
    ack = c.command(
        M.MAV_CMD_DO_REPOSITION,
        -1,
        1,
        0,
        math.nan,
        use_int=True,
        x=round(lat * 1e7),
        y=round(121.4337 * 1e7),
        z=3.0,
        frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    )
    assert ack.result == ACCEPTED
    c.run(12.0)
    lp = c.last("LOCAL_POSITION_NED")
    assert lp.x == pytest.approx(5.0, abs=0.4) and abs(lp.y) < 0.4
    assert -lp.z == pytest.approx(3.0, abs=0.3)
