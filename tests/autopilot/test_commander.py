"""The commander and its watchers on a scripted vehicle state, without MAVLink: the geofence,
the battery thresholds, every offboard-loss action (COM_OBL_RC_ACT) and the auto-disarms.

GIVEN a commander armed in flight, WHEN the state crosses a limit, THEN the mode, the motors
and what is announced are PX4's (docs/px4-compat.md)."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.commander import Commander
from autopilot.failsafes import BatteryLevel, Failsafe
from common.mavlink.dialect import LandedState, Severity, mavlink
from common.mavlink.px4 import OffboardLossAction, Px4Mode
from sim.gains import CommanderParams
from sim.setpoint import local_setpoint
from tests.autopilot.conftest import vehicle_state as state

ORIGIN = (31.0, 121.0, 5.0)


def texts(c: Commander) -> list[str]:
    out = [e.text for e in c.events]
    c.events.clear()
    return out


def flying(params: CommanderParams | None = None) -> Commander:
    """A commander armed on the ground at t = 0, then in the air at 3 m, holding."""
    c = Commander(params or CommanderParams(), ORIGIN)
    assert c.arm(state(0.0, landed=True)).ok
    c.update(state(0.1, (0.0, 0.0, 3.0)))
    c.set_mode(Px4Mode.LOITER, state(0.2, (0.0, 0.0, 3.0)))
    c.events.clear()
    return c


# -- the geofence ----------------------------------------------------------------------


def test_a_horizontal_breach_returns_once_per_excursion():
    c = flying(CommanderParams(geofence_radius=20.0))
    c.update(state(1.0, (19.0, 0.0, 3.0)))
    assert c.mode == Px4Mode.LOITER and texts(c) == []
    c.update(state(1.1, (21.0, 0.0, 3.0)))
    assert c.mode == Px4Mode.RTL
    assert texts(c)[0] == "Geofence breached: returning"
    c.set_mode(Px4Mode.LOITER, state(1.2, (21.0, 0.0, 3.0)))  # the operator takes over
    texts(c)
    c.update(state(1.3, (22.0, 0.0, 3.0)))  # still outside: the same excursion
    assert c.mode == Px4Mode.LOITER and texts(c) == []
    c.update(state(1.4, (10.0, 0.0, 3.0)))  # back inside
    c.update(state(1.5, (21.0, 0.0, 3.0)))  # a new excursion
    assert c.mode == Px4Mode.RTL


def test_a_vertical_breach_returns_and_zero_turns_the_fence_off():
    c = flying(CommanderParams(geofence_height=10.0))
    c.update(state(1.0, (0.0, 0.0, 10.5)))
    assert c.mode == Px4Mode.RTL
    c = flying(CommanderParams(geofence_radius=0.0, geofence_height=0.0))
    c.update(state(1.0, (500.0, 0.0, 200.0)))
    assert c.mode == Px4Mode.LOITER


def test_a_breach_while_landing_does_not_start_a_return():
    c = flying(CommanderParams(geofence_radius=20.0))
    c.land(state(1.0, (0.0, 0.0, 3.0)))
    c.update(state(1.1, (25.0, 0.0, 2.0)))
    assert c.mode == Px4Mode.LAND


# -- the battery -----------------------------------------------------------------------


def test_battery_thresholds_warn_return_and_land_each_once():
    c = flying()
    p = c.params
    c.update(state(1.0, (0, 0, 3), charge=p.battery_warn - 0.01))
    assert texts(c) == ["Low battery: 24% remaining"] and c.mode == Px4Mode.LOITER
    assert c.battery.level == BatteryLevel.LOW
    c.update(state(1.1, (0, 0, 3), charge=p.battery_warn - 0.02))
    assert texts(c) == []  # once
    c.update(state(1.2, (0, 0, 3), charge=p.battery_critical - 0.01))
    assert texts(c)[0] == "Critical battery: 14%, returning" and c.mode == Px4Mode.RTL
    assert c.system_status() == mavlink.MAV_STATE_CRITICAL
    c.update(state(1.3, (0, 0, 3), charge=p.battery_emergency - 0.01))
    assert texts(c)[0] == "Battery emergency: 6%, landing" and c.mode == Px4Mode.LAND


def test_a_critical_battery_on_the_ground_does_not_take_off():
    c = Commander(CommanderParams(), ORIGIN)
    c.arm(state(0.0, landed=True))
    c.update(state(0.1, landed=True, charge=0.1))
    assert c.mode == Px4Mode.POSCTL
    assert "Critical battery" in " ".join(texts(c))


# -- offboard loss ---------------------------------------------------------------------


def in_offboard(action: int) -> Commander:
    c = flying(CommanderParams(offboard_loss_action=action))
    sp = local_setpoint(pos=(0.0, 0.0, 3.0))
    c.offboard_input(sp, 1.0)
    assert c.set_mode(Px4Mode.OFFBOARD, state(1.0, (0, 0, 3))).ok
    c.update(state(1.0, (0, 0, 3)))
    texts(c)
    return c


@pytest.mark.parametrize("action", list(OffboardLossAction))
def test_every_offboard_loss_action(action):
    """Hold for COM_FAIL_ACT_T once setpoints are COM_OF_LOSS_T old, then the action."""
    c = in_offboard(action)
    p = c.params
    lost_at = 1.0 + p.offboard_loss_timeout
    c.update(state(lost_at - 0.01, (0, 0, 3)))
    assert c.mode == Px4Mode.OFFBOARD  # still fresh
    c.update(state(lost_at + 0.01, (0, 0, 3)))
    assert c.mode == Px4Mode.LOITER and c.failsafe.active == Failsafe.OFFBOARD_LOSS
    assert "Failsafe: offboard setpoints lost, holding" in texts(c)
    assert c.system_status() == mavlink.MAV_STATE_CRITICAL
    act_at = lost_at + 0.01 + p.failsafe_hold_time
    c.update(state(act_at - 0.02, (0, 0, 3)))
    assert c.mode == Px4Mode.LOITER and c.armed
    c.update(state(act_at + 0.01, (0, 0, 3)))
    said = texts(c)
    expected = {
        OffboardLossAction.RETURN: (Px4Mode.RTL, True, "Failsafe: returning"),
        OffboardLossAction.LAND: (Px4Mode.LAND, True, "Failsafe: landing"),
        # disarmed, back in the mode the user chose (PX4's mode after disarming)
        OffboardLossAction.TERMINATE: (Px4Mode.OFFBOARD, False, "Failsafe: motors off"),
        OffboardLossAction.DISARM: (Px4Mode.OFFBOARD, False, "Failsafe: motors off"),
    }.get(action, (Px4Mode.LOITER, True, None))  # no R/C: position, altitude, stabilized hold
    mode, armed, text = expected
    assert (c.mode, c.armed) == (mode, armed)
    if text:
        assert said[0] == text
    else:
        assert said == []
    c.update(state(act_at + 10.0, (0, 0, 3)))  # acted once
    assert text is None or text not in texts(c)


def test_a_new_request_ends_the_failsafe():
    c = in_offboard(OffboardLossAction.LAND)
    c.update(state(3.0, (0, 0, 3)))
    assert c.failsafe.active is not None
    c.set_mode(Px4Mode.LOITER, state(3.1, (0, 0, 3)))
    assert c.failsafe.active is None
    c.update(state(20.0, (0, 0, 3)))
    assert c.mode == Px4Mode.LOITER  # no landing later


def test_a_returns_climb_is_in_the_air_and_a_take_offs_is_taking_off():
    c = flying()  # at 3 m, below the return altitude: the return climbs first
    assert c.rtl(state(1.0, (5.0, 0.0, 3.0))).ok
    c.update(state(1.1, (5.0, 0.0, 3.2)))
    assert c.mode == Px4Mode.RTL and c.landed_state(state(1.2, (5.0, 0.0, 3.2))) == (
        LandedState.IN_AIR
    )
    c = Commander(CommanderParams(), ORIGIN)
    assert c.takeoff(state(0.0, landed=True)).ok and c.arm(state(0.0, landed=True)).ok
    assert c.landed_state(state(0.5, (0.0, 0.0, 0.5))) == LandedState.TAKEOFF


# -- landing ---------------------------------------------------------------------------


def test_auto_disarm_after_landing_and_without_take_off():
    c = flying()
    c.land(state(1.0, (0, 0, 3)))
    texts(c)
    c.update(state(5.0, (0, 0, 0), landed=True))
    assert texts(c) == ["Landing detected"] and c.armed
    c.update(state(5.0 + c.params.disarm_after_land, (0, 0, 0), landed=True))
    assert not c.armed and texts(c) == ["Disarmed: landed", "Mode AUTO.LOITER"]
    assert c.landed_state(state(9.0, landed=True)) == LandedState.ON_GROUND

    c = Commander(CommanderParams(), ORIGIN)
    c.arm(state(0.0, landed=True))
    c.update(state(c.params.disarm_preflight - 0.1, landed=True))
    assert c.armed
    c.update(state(c.params.disarm_preflight, landed=True))
    assert not c.armed
    assert texts(c)[-1] == f"Disarmed: no take-off within {c.params.disarm_preflight:g} s"


def test_a_disarm_returns_to_the_last_mode_chosen_that_allows_arming():
    """PX4's mode after disarming: a script that lands (AUTO.LAND, auto-disarm) arms again
    for its next flight; in Land or Return itself arming is refused, in PX4's words."""
    c = Commander(CommanderParams(), ORIGIN)
    assert c.set_mode(Px4Mode.MISSION, state(0.0, landed=True)).result != 0  # no mission
    assert c.takeoff(state(0.0, landed=True)).ok and c.mode == Px4Mode.TAKEOFF
    assert c.arm(state(0.1, landed=True)).ok
    c.update(state(0.2, (0, 0, 2.5)))
    assert c.mode == Px4Mode.TAKEOFF  # still climbing: a take-off is never returned to
    assert c.land(state(1.0, (0, 0, 2.5))).ok and c.mode == Px4Mode.LAND
    c.update(state(5.0, (0, 0, 0), landed=True))
    c.update(state(5.0 + c.params.disarm_after_land, (0, 0, 0), landed=True))
    assert not c.armed and c.mode == Px4Mode.POSCTL  # the mode it started in
    assert c.arm(state(9.0, landed=True)).ok

    c = Commander(CommanderParams(), ORIGIN)
    assert c.set_mode(Px4Mode.LAND, state(0.0, landed=True)).ok
    texts(c)
    refused = c.arm(state(0.1, landed=True))
    assert not refused.ok and refused.reason == "Arming denied: Mode not suitable for arming"
    assert c.set_mode(Px4Mode.LOITER, state(0.2, landed=True)).ok
    assert c.arm(state(0.3, landed=True)).ok


def test_events_carry_their_severity():
    c = flying(CommanderParams(geofence_radius=5.0))
    c.update(state(1.0, (6.0, 0.0, 3.0)))
    fence = [e for e in c.events if e.text.startswith("Geofence")]
    assert fence[0].severity == Severity.CRITICAL
    assert dataclasses.is_dataclass(fence[0])
