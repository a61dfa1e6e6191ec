"""Every handler answers every bad number (#25): each command the vehicle handles (COMMAND_LONG
and COMMAND_INT) with each parameter in turn at NaN, +-inf, the float32 extremes and +-2^31,
and every field of every message the endpoint reads at the extremes of its type
(`tests/boundaries.py`), on the ground and in flight (the simulated vehicle), and on the
ground behind the bridge (its emulated LLP on a modelled serial line).

For each input: the answer the protocol gives (COMMAND_ACK, MISSION_ACK or a request,
PARAM_VALUE, ...), no fault counted, nothing changed where the input was refused (a COMMAND_ACK
that is not ACCEPTED, a MISSION_ACK error, a parameter or setpoint refused), nothing absurd
taken where it was accepted (a target farther than any flight, a speed no vehicle flies),
and the vehicle still answering. In process, through a real loopback link, with no waiting:
the vehicle's time moves only between groups of inputs, once per field.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from autopilot import parameters
from common.mavlink.px4 import LOCKSTEP_COMMAND, Px4Mode
from tests.autopilot.boundary_cases import (
    ALT,
    POSITION_ONLY,
    M,
    command_baselines,
    command_cases,
    command_int,
    command_long,
    for_me,
    message_cases,
    run_cases,
    waypoint,
)
from tests.autopilot.endpoint_harness import start
from tests.boundaries import pack, variants
from tests.fuzzing import ENCODER, SYSID, EndpointRig, bridge_rig, sim_rig


def settle(rig: EndpointRig, seconds: float) -> None:
    for _ in range(round(seconds / 0.02)):
        rig.advance()


def fly(rig: EndpointRig) -> None:
    """Arm, take off and hover at 2.5 m, with a two-waypoint mission uploaded."""
    settle(rig, 2.0)
    for msg in (M.MAVLink_mission_count_message(SYSID, 1, 2, 0), waypoint(0), waypoint(1)):
        rig.exchange(pack(msg, ENCODER))
    assert len(rig.endpoint.mission.items) == 2
    for command, params in (
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, math.nan)),
    ):
        acks = [r for r in rig.exchange(pack(command_long(command, params), ENCODER))
                if r.get_type() == "COMMAND_ACK"]  # fmt: skip
        assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED, acks
    settle(rig, 6.0)
    assert rig.endpoint.state.pos_enu[2] > 2.0 and rig.endpoint.commander.armed


def offboard(rig: EndpointRig) -> None:
    """Fly, then in offboard (setpoints held until their stamp, as in lockstep)."""
    fly(rig)
    rig.endpoint.serve_stamped()
    here = rig.endpoint.state.pos_enu
    hold = M.MAVLink_set_position_target_local_ned_message(
        rig.endpoint.now_ms, SYSID, 1, M.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
        here[1], here[0], -here[2], 0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    rig.exchange(pack(hold, ENCODER))
    mode = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *Px4Mode.OFFBOARD.value, 0, 0, 0, 0)
    rig.exchange(pack(command_long(M.MAV_CMD_DO_SET_MODE, mode), ENCODER))
    assert rig.endpoint.commander.mode == Px4Mode.OFFBOARD


STATES: dict[str, tuple[Callable[[], EndpointRig], Callable[[EndpointRig], None], bool]] = {
    "sim on the ground": (sim_rig, lambda rig: settle(rig, 0.2), True),
    "sim in flight": (sim_rig, fly, True),
    "sim in offboard": (sim_rig, offboard, False),  # the setpoints flown: messages only
    "bridge on the ground": (bridge_rig, lambda rig: settle(rig, 0.2), True),
}


@pytest.mark.parametrize("where", list(STATES))
def test_every_command_and_message_at_its_boundaries(where, monkeypatch):
    # A list is answered once a second per requester (tested with the parameters); here each
    # PARAM_REQUEST_LIST, however quick after the one before, must be answered.
    monkeypatch.setattr(parameters, "LIST_EVERY", 0.0)
    make, prepare, commands = STATES[where]
    rig = make()
    try:
        prepare(rig)
        alt = ALT + 3.0
        handled = set(rig.endpoint.commands._table) | set(rig.endpoint.commands.extra)
        assert handled <= {c for c, _ in command_baselines(alt)}  # every command the vehicle has
        m, problems = run_cases(rig, message_cases())
        n, more = run_cases(rig, command_cases(alt)) if commands else (0, [])
        assert not problems + more, "\n".join((problems + more)[:60])
        assert m > 800 and (n > 1400 or not commands) and rig.endpoint.counters.faults == 0
    finally:
        rig.close()


def test_the_lockstep_grant_at_its_boundaries():
    """The grant of a lockstep vehicle (`sim.server`): at NaN or beyond `GRANT_MAX_MS` it is
    refused at once; otherwise run and acknowledged. The vehicle answers a good one after."""
    vehicle, c = start()
    try:
        c.run(0.1)
        forms = (
            command_long(LOCKSTEP_COMMAND, (0, 0, 0, 0, 0, 0, 0)),
            command_int(LOCKSTEP_COMMAND, (0, 0, 0, 0, 0, 0, 0), 0),
        )
        problems = []
        for v in (v for form in forms for v in variants(form, skip=("command",))):
            c.conn.mav.send(v.msg)
            if for_me(v.msg):
                ack = c.wait("COMMAND_ACK", lambda m: m.command == LOCKSTEP_COMMAND, timeout=5)
                reached = ack.result == M.MAV_RESULT_ACCEPTED and ack.result_param2 <= c.t_ms + 1
                if not (ack.result == M.MAV_RESULT_DENIED or reached):
                    problems.append(f"{v}: {ack}")
            c.run(0.0)  # a good grant is acknowledged after it (the one above, if any, too)
        assert not problems, "\n".join(problems)
        c.run(0.1)
        assert vehicle.server.endpoint.counters.faults == 0
    finally:
        c.close()
        vehicle.stop()
