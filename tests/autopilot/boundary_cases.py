"""The cases of the boundary-value tests (#25) and their judges: each command and message
field at each boundary (`tests/boundaries.py`), what answer each must get, what a refusal must
leave unchanged (`snapshot`) and what an accepted input must not plan (`absurd_plan`), and
`run_cases`, which sends them through a rig and lists the problems."""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from autopilot.endpoint import Px4Endpoint
from autopilot.mission import item_target_enu
from autopilot.navigator import Navigator
from common.mavlink.dialect import Message, mavlink
from common.mavlink.px4 import LOCKSTEP_COMMAND, Px4Mode
from tests.boundaries import Variant, pack, variants
from tests.fuzzing import ENCODER, HOME, SYSID, EndpointRig

M = mavlink
REFUSALS = (
    M.MAV_RESULT_DENIED,
    M.MAV_RESULT_TEMPORARILY_REJECTED,
    M.MAV_RESULT_UNSUPPORTED,
    M.MAV_RESULT_FAILED,
)
FAR = 20_000.0
"""[m] Nothing the vehicle takes may send it higher or lower than this (the bound is 10 km)."""
GLOBE = 5e7
"""[m] Nor farther away than any place on the globe (a waypoint far away is a plan)."""
FAST = 100.0
"""[m/s] Nor faster."""
LAT, LON, ALT = HOME
HERE_E7 = (round(LAT * 1e7), round(LON * 1e7))
POSITION_ONLY = 0x9F8  # SET_POSITION_TARGET type_mask: position and yaw
ATTITUDE_ONLY = 0x07  # SET_ATTITUDE_TARGET: the quaternion and thrust, no rates
RATES_ONLY = 0x80


# -- what the vehicle is, and what it takes -----------------------------------------------


def snapshot(rig: EndpointRig) -> bytes:
    """Everything an input could change, as bytes (NaN equals NaN there)."""
    ep = rig.endpoint
    c = ep.commander
    nav = c.nav
    return pickle.dumps(
        (
            c.mode,
            c.arming.state,
            c.modes.after_disarm,
            c._takeoff_height,
            c.home_enu,
            c._offboard_sp,
            c._offboard_time,
            list(nav.tasks),
            nav.mission,
            nav.mission_seq,
            nav.in_mission,
            nav.speed,
            ep.mission.items,
            ep.parameters.table.params,
            ep.backend.params,
            c.params,
            {k: dict(s.interval) for k, s in ep.schedules.items()},
            ep.setpoints.pending,
        )
    )


def _points(task: object) -> Iterator[tuple[str, object]]:
    for name in ("pos", "end", "start_pos", "xy"):
        if hasattr(task, name):
            yield name, getattr(task, name)
    move = getattr(task, "move", None)
    if move is not None:
        yield "move.end", move.end


def _beyond(a: object) -> bool:
    """An ENU point that is infinite, or beyond `GLOBE` or `FAR` up (NaN: not set)."""
    v = np.where(np.isnan(np.asarray(a, dtype=float)), 0.0, a)
    return bool(np.any(np.isinf(v)) or np.any(np.abs(v) > GLOBE) or abs(v[-1]) > FAR)


def _absurd_tasks(nav: Navigator) -> Iterator[str]:
    for task in nav.tasks:
        kind = type(task).__name__
        yield from (f"{kind}.{name} {v}" for name, v in _points(task) if _beyond(v))
        for name in ("speed", "yaw"):
            v = getattr(task, name, 0.0)
            if not math.isfinite(v) or abs(v) > FAST:
                yield f"{kind}.{name} {v}"
        move = getattr(task, "move", None)
        if move is not None and move.speed > FAST:
            yield f"move speed {move.speed}"


def _absurd_mission(ep: Px4Endpoint) -> Iterator[str]:
    c = ep.commander
    for item in c.nav.mission:
        if item.command < 100 and (item.x or item.y):
            target = item_target_enu(item, ep.origin, c.home_alt_amsl)
            if _beyond(target):
                yield f"mission item {item.seq} at {target}"
        if item.command == M.MAV_CMD_DO_CHANGE_SPEED and item.param2 > FAST:
            yield f"mission speed {item.param2}"


def absurd_plan(rig: EndpointRig) -> list[str]:
    """What the vehicle took that no flight asks for: targets beyond `FAR` or `GLOBE`, speeds beyond
    `FAST`, infinities (NaN is "not set" in a setpoint, so it may stay), a setpoint held
    for later than any flight lasts."""
    ep = rig.endpoint
    c = ep.commander
    found = list(_absurd_tasks(c.nav)) + list(_absurd_mission(ep))
    if not 0 <= c._takeoff_height <= FAR:
        found.append(f"take-off height {c._takeoff_height}")
    if c.nav.speed is not None and not 0 < c.nav.speed <= FAST:
        found.append(f"speed {c.nav.speed}")
    if ep.stamped is not None and len(ep.stamped):
        latest = max(held[0] for held in ep.stamped._heap)
        if latest - ep.now_ms > 60_000:
            found.append(f"a setpoint held for {latest - ep.now_ms} ms")
    sp = c._offboard_sp
    if sp is not None:
        found += [f"offboard {n} {sp[0][n]}" for n in ("pos", "vel", "acc") if _beyond(sp[0][n])]
    return found


# -- the inputs ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """An input, what must come before it, and the answer the protocol gives."""

    variant: Variant
    before: tuple[Message, ...] = ()
    answer: Callable[[Message, list[Message]], str | None] = field(default=lambda m, r: None)
    """The problem with the replies (None: the answer is right)."""


def for_me(msg: Message) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, SYSID) and tc in (0, 1)


def _one(kinds: tuple[str, ...], replies: list[Message], want: bool) -> str | None:
    got = [r for r in replies if r.get_type() in kinds]
    if want and not got:
        return f"no {'/'.join(kinds)} (got {sorted({r.get_type() for r in replies})})"
    if not want and got:
        return f"an answer to an input not for this vehicle: {got[0]}"
    return None


def command_ack(msg: Message, replies: list[Message]) -> str | None:
    acks = [r for r in replies if r.get_type() == "COMMAND_ACK" and r.command == msg.command]
    if not for_me(msg):
        return f"acknowledged a command for another vehicle: {acks[0]}" if acks else None
    if len(acks) != 1:
        return f"{len(acks)} COMMAND_ACKs"
    return None


def replies_with(*kinds: str) -> Callable[[Message, list[Message]], str | None]:
    return lambda msg, replies: _one(kinds, replies, for_me(msg))


def _refused(msg: Message, replies: list[Message], counted: bool) -> bool:
    if counted:
        return True
    for r in replies:
        if r.get_type() == "COMMAND_ACK" and r.command == msg.command and r.result in REFUSALS:
            return True
        if r.get_type() == "MISSION_ACK" and r.type != M.MAV_MISSION_ACCEPTED:
            return True
    return False


def command_long(command: int, params: tuple[float, ...]) -> Message:
    return M.MAVLink_command_long_message(SYSID, 1, command, 0, *params)


def command_int(command: int, params: tuple[float, ...], frame: int) -> Message:
    p = list(params)
    x, y = (round(v) if math.isfinite(v) else 0 for v in p[4:6])
    return M.MAVLink_command_int_message(SYSID, 1, frame, command, 0, 0, *p[:4], x, y, p[6])


def command_baselines(alt_amsl: float) -> list[tuple[int, tuple[float, ...]]]:
    """Each command the vehicle handles with valid parameters (those that change most come
    last: a termination, an arm or disarm)."""
    nan = math.nan
    auto_loiter = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3, 0, 0, 0, 0)
    table = [
        (M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, 100_000, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_GET_HOME_POSITION, (0, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_DO_CHANGE_SPEED, (1, 2.0, -1, 0, 0, 0, 0)),
        (M.MAV_CMD_DO_SET_MISSION_CURRENT, (0, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_DO_REPOSITION, (-1, 1, 0, nan, LAT, LON, alt_amsl)),
        (M.MAV_CMD_DO_SET_MODE, auto_loiter),
        (M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, nan, nan, nan, nan)),
        (M.MAV_CMD_MISSION_START, (0, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_DO_SET_MODE, auto_loiter),
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_NAV_LAND, (0, 0, 0, nan, nan, nan, nan)),
        (LOCKSTEP_COMMAND, (0, 0, 0, 0, 0, 0, 0)),  # not served here: UNSUPPORTED
        (0, (0, 0, 0, 0, 0, 0, 0)),  # no such command: UNSUPPORTED
        (M.MAV_CMD_DO_FLIGHTTERMINATION, (0, 0, 0, 0, 0, 0, 0)),
        (M.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0)),
    ]
    return table


def command_cases(alt_amsl: float) -> Iterator[list[Case]]:
    """Per command and form (long, int): its variants, one group each."""
    for command, params in command_baselines(alt_amsl):
        long_form = command_long(command, params)
        yield [Case(v, answer=command_ack) for v in variants(long_form, skip=("command",))]
        frame = M.MAV_FRAME_GLOBAL_INT
        int_form = command_int(
            command, (*params[:4], *(v * 1e7 for v in params[4:6]), params[6]), frame
        )
        yield [Case(v, answer=command_ack) for v in variants(int_form, skip=("command",))]


def message_cases() -> Iterator[list[Case]]:
    """Every other message the endpoint reads, one group per field."""
    z = -3.0
    local = M.MAVLink_set_position_target_local_ned_message
    for mask in (POSITION_ONLY, 0):
        msg = local(0, SYSID, 1, M.MAV_FRAME_LOCAL_NED, mask, 0, 0, z, 0, 0, 0, 0, 0, 0, 0, 0)
        yield [Case(v) for v in variants(msg)]
    glob = M.MAVLink_set_position_target_global_int_message
    for mask in (POSITION_ONLY, 0):
        msg = glob(
            0, SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, *HERE_E7, 3.0, *[0.0] * 8
        )
        yield [Case(v) for v in variants(msg)]
    att = M.MAVLink_set_attitude_target_message
    yield [Case(v) for v in variants(att(0, SYSID, 1, ATTITUDE_ONLY, [1, 0, 0, 0], 0, 0, 0, 0.5))]
    yield [Case(v) for v in variants(att(0, SYSID, 1, RATES_ONLY, [1, 0, 0, 0], 0.1, 0, 0, 0.5))]
    loiter = Px4Mode.LOITER
    custom = (loiter.value[0] << 16) | (loiter.value[1] << 24)
    yield [
        Case(v)
        for v in variants(
            M.MAVLink_set_mode_message(SYSID, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom)
        )
    ]
    for name, value, kind in (
        (b"MPC_XY_CRUISE", 2.0, M.MAV_PARAM_TYPE_REAL32),
        (b"COM_POSCTL_NAVL", 0.0, M.MAV_PARAM_TYPE_INT32),
    ):
        msg = M.MAVLink_param_set_message(SYSID, 1, name, value, kind)
        yield [Case(v, answer=param_value) for v in variants(msg)]
    read = M.MAVLink_param_request_read_message(SYSID, 1, b"MPC_XY_CRUISE", -1)
    yield [Case(v, answer=param_value) for v in variants(read)]
    plist = M.MAVLink_param_request_list_message(SYSID, 1)
    yield [Case(v, answer=replies_with("PARAM_VALUE")) for v in variants(plist)]
    count = M.MAVLink_mission_count_message(SYSID, 1, 2, 0)
    yield [
        Case(v, answer=replies_with("MISSION_REQUEST_INT", "MISSION_ACK")) for v in variants(count)
    ]
    one = (M.MAVLink_mission_count_message(SYSID, 1, 1, 0),)
    item = waypoint(0)
    yield [Case(v, one, mission_item_ack) for v in variants(item)]
    legacy = M.MAVLink_mission_item_message(
        SYSID, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, math.nan, LAT, LON, 3.0, 0,
    )  # fmt: skip
    yield [Case(v, one, mission_item_ack) for v in variants(legacy)]
    speed = M.MAVLink_mission_item_int_message(
        SYSID, 1, 0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1, 2.0, -1, 0, 0, 0, 0, 0
    )
    yield [Case(v, one, mission_item_ack) for v in variants(speed)]
    for request in (
        M.MAVLink_mission_request_int_message(SYSID, 1, 0, 0),
        M.MAVLink_mission_request_message(SYSID, 1, 0, 0),
    ):
        yield [
            Case(v, answer=replies_with("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"))
            for v in variants(request)
        ]
    rlist = M.MAVLink_mission_request_list_message(SYSID, 1, 0)
    yield [Case(v, answer=replies_with("MISSION_COUNT")) for v in variants(rlist)]
    yield [Case(v) for v in variants(M.MAVLink_mission_ack_message(SYSID, 1, 0, 0))]
    current = M.MAVLink_mission_set_current_message(SYSID, 1, 0)
    yield [Case(v, answer=mission_current) for v in variants(current)]
    clear = M.MAVLink_mission_clear_all_message(SYSID, 1, 0)
    yield [Case(v, answer=replies_with("MISSION_ACK")) for v in variants(clear)]
    manual = M.MAVLink_manual_control_message(SYSID, 0, 0, 500, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    yield [Case(v) for v in variants(manual)]
    yield [Case(v, answer=timesync) for v in variants(M.MAVLink_timesync_message(0, 12345))]
    yield [Case(v, answer=ping) for v in variants(M.MAVLink_ping_message(1, 2, 0, 0))]
    heartbeat = M.MAVLink_heartbeat_message(
        M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3
    )
    yield [Case(v) for v in variants(heartbeat)]
    yield [Case(v) for v in variants(M.MAVLink_system_time_message(1, 2))]
    yield [Case(v) for v in variants(M.MAVLink_request_data_stream_message(SYSID, 1, 0, 4, 1))]


def waypoint(seq: int) -> Message:
    return M.MAVLink_mission_item_int_message(
        SYSID, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, math.nan, *HERE_E7, 3.0, 0,
    )  # fmt: skip


def param_value(msg: Message, replies: list[Message]) -> str | None:
    """A parameter read or set is answered with its PARAM_VALUE when it names one."""
    name = msg.param_id if isinstance(msg.param_id, bytes) else msg.param_id.encode()
    name = name.split(b"\0", 1)[0]
    by_index = msg.get_type() == "PARAM_REQUEST_READ" and msg.param_index >= 0
    exists = name in (b"MPC_XY_CRUISE", b"COM_POSCTL_NAVL") and not by_index
    if by_index:
        exists = msg.param_index < 60  # the vehicle has some 50: index 32767 names none
    values = [r for r in replies if r.get_type() == "PARAM_VALUE"]
    if for_me(msg) and exists and not values:
        return "no PARAM_VALUE"
    if not (for_me(msg) and exists) and values and not by_index:
        return f"a PARAM_VALUE for no parameter: {values[0]}"
    return None


def mission_item_ack(msg: Message, replies: list[Message]) -> str | None:
    """An item asked for (seq 0 of a mission upload) is answered with MISSION_ACK."""
    asked = msg.seq == 0 and msg.mission_type == 0
    return _one(("MISSION_ACK",), replies, for_me(msg) and asked) if asked else None


def mission_current(msg: Message, replies: list[Message]) -> str | None:
    """MISSION_SET_CURRENT is answered with MISSION_CURRENT, or a STATUSTEXT saying why not."""
    return _one(("MISSION_CURRENT", "STATUSTEXT"), replies, for_me(msg))


def timesync(msg: Message, replies: list[Message]) -> str | None:
    return _one(("TIMESYNC",), replies, msg.tc1 == 0)


def ping(msg: Message, replies: list[Message]) -> str | None:
    """A PING to all (target 0) is answered."""
    return _one(("PING",), replies, for_me(msg)) if msg.target_system == 0 else None


# -- the run ------------------------------------------------------------------------------


def still_answers(rig: EndpointRig) -> bool:
    """A good command gets its COMMAND_ACK and the message it asks for."""
    ask = command_long(
        M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    )
    got = {r.get_type() for r in rig.exchange(pack(ask, ENCODER))}
    return {"COMMAND_ACK", "AUTOPILOT_VERSION"} <= got


def run_cases(rig: EndpointRig, groups: Iterator[list[Case]]) -> tuple[int, list[str]]:
    """Every case of every group (the vehicle ticked between groups); (cases, problems)."""
    problems: list[str] = []
    n = 0
    ep = rig.endpoint
    for group in groups:
        for case in group:
            n += 1
            for msg in case.before:
                rig.exchange(pack(msg, ENCODER))
            faults, refused = ep.counters.faults, ep.counters.refused
            before = snapshot(rig)
            replies = rig.exchange(pack(case.variant.msg, ENCODER))
            found = []
            if ep.counters.faults != faults:
                found.append("a fault")
            wrong = case.answer(case.variant.msg, replies)
            if wrong:
                found.append(wrong)
            if _refused(case.variant.msg, replies, ep.counters.refused > refused):
                if snapshot(rig) != before:
                    found.append("refused, yet the vehicle changed")
            else:
                found += absurd_plan(rig)
            if not still_answers(rig):
                found.append("no longer answers")
            problems += [f"{case.variant}: {p}" for p in found]
        faults = ep.counters.faults
        rig.advance()
        if ep.counters.faults != faults:
            problems.append(f"after {group[0].variant.msg.get_type()}: a fault in the tick")
    return n, problems
