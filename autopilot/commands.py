"""COMMAND_LONG and COMMAND_INT on the vehicle's side: one handler per MAV_CMD, each
returning the outcome the endpoint acknowledges (COMMAND_ACK) and announces.

The handlers act through the endpoint's commander (modes, arming, take-off, land, return,
reposition, mission), its backend (a kill reaches the motors even when the commander did
not start them) and its telemetry schedules (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE). A
command without a handler is UNSUPPORTED; the owner of the loop may add its own (the
lockstep grant). NaN parameters mean "default" everywhere, as MAVSDK sends them
(docs/px4-compat.md). Every other number is checked before it is used: an infinity, a
coordinate off the globe, an altitude beyond `limits.FARTHEST` or a speed beyond the
vehicle's limit is refused with DENIED and said, and changes nothing
(tests/autopilot/test_boundaries.py sends each parameter of each command at NaN, the
infinities, the float32 extremes and +-2^31).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from autopilot.limits import FARTHEST
from autopilot.outcomes import Event, Outcome
from common.frames import yaw_ned_to_enu
from common.mavlink.dialect import Message, Severity, mavlink
from common.mavlink.links import Link
from common.mavlink.px4 import FORCE_MAGIC, Px4Mode

if TYPE_CHECKING:
    from autopilot.endpoint import Px4Endpoint

__all__ = ["CommandArgs", "CommandHandlers", "Handler"]

M = mavlink
UNSUPPORTED_REQUESTS = {300, 395, 397, 435}
"""REQUEST_MESSAGE ids answered UNSUPPORTED: PROTOCOL_VERSION, COMPONENT_INFORMATION,
COMPONENT_METADATA, AVAILABLE_MODES (pymavlink's common dialect has no definitions)."""
RELATIVE_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


@dataclass(frozen=True)
class CommandArgs:
    """A COMMAND_LONG or COMMAND_INT, uniformly (for COMMAND_INT, x and y are degrees e7)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    is_int: bool
    frame: int
    src: tuple[int, int]

    @classmethod
    def from_msg(cls, msg: Message) -> CommandArgs:
        """The arguments of a received COMMAND_LONG or COMMAND_INT."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "COMMAND_INT":
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                float(msg.x),
                float(msg.y),
                msg.z,
            )
            return cls(msg.command, params, True, msg.frame, src)
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        return cls(msg.command, params, False, M.MAV_FRAME_GLOBAL, src)

    def p(self, i: int) -> float:
        """Param i (1-7) as a float (NaN stays NaN)."""
        return float(self.params[i - 1])

    def latlon(self) -> tuple[float, float]:
        """Params 5 and 6 as degrees (NaN when not given; 0/0 counts as not given)."""
        lat, lon = self.params[4], self.params[5]
        if self.is_int:
            lat, lon = lat * 1e-7, lon * 1e-7
        if not (math.isfinite(lat) and math.isfinite(lon)) or (lat == 0 and lon == 0):
            return math.nan, math.nan
        return lat, lon


Handler = Callable[[CommandArgs, Link], Outcome | None]
"""A command handler: the outcome to acknowledge, or None when it will acknowledge later."""


class CommandHandlers:
    """The vehicle's commands, by MAV_CMD id."""

    def __init__(self, endpoint: Px4Endpoint) -> None:
        self.ep = endpoint
        self.extra: dict[int, Handler] = {}
        """Commands the loop's owner handles (the lockstep grant)."""
        self._table: dict[int, Handler] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: lambda a, ln: self.ep.commander.land(self.ep.state),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda a, ln: self.ep.commander.rtl(self.ep.state),
            M.MAV_CMD_DO_SET_MODE: self._set_mode,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._home,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            M.MAV_CMD_DO_FLIGHTTERMINATION: self._terminate,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._mission_current,
            M.MAV_CMD_MISSION_START: self._mission_start,
        }

    def handle(self, args: CommandArgs, link: Link) -> Outcome | None:
        """Run the command's handler: its outcome, or None if it answers later."""
        handler = self._table.get(args.command) or self.extra.get(args.command)
        if handler is None:
            return Outcome(M.MAV_RESULT_UNSUPPORTED)
        return handler(args, link)

    def _refuse(self, result: int, text: str) -> Outcome:
        self.ep.commander.events.append(Event(Severity.CRITICAL, text))
        return Outcome(result, text)

    def _arm(self, a: CommandArgs, link: Link) -> Outcome:
        action = a.p(1)  # PX4: lroundf(param1), 0 or 1 (0.5 arms, as it did here)
        if not (math.isfinite(action) and -0.5 < action < 1.5):
            return self._refuse(M.MAV_RESULT_DENIED, f"Unsupported ARM_DISARM param: {action:g}")
        force = round(a.p(2)) == FORCE_MAGIC if math.isfinite(a.p(2)) else False
        if action >= 0.5:
            return self.ep.commander.arm(self.ep.state, force)
        if force:
            self.ep.backend.disarm()  # a kill acts even on motors the commander did not start
        return self.ep.commander.disarm(self.ep.state, force)

    def _takeoff(self, a: CommandArgs, link: Link) -> Outcome:
        alt = a.p(7)
        if math.isinf(alt) or abs(alt - self.ep.origin[2]) > FARTHEST:  # (NaN: the default)
            return self._refuse(M.MAV_RESULT_DENIED, f"Takeoff denied: altitude {alt:g} m")
        return self.ep.commander.takeoff(self.ep.state, alt)

    def _set_mode(self, a: CommandArgs, link: Link) -> Outcome:
        if not (math.isfinite(a.p(1)) and int(a.p(1)) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return self._refuse(M.MAV_RESULT_DENIED, "Mode change denied: PX4 modes only")
        main = int(a.p(2)) if math.isfinite(a.p(2)) else -1
        sub = int(a.p(3)) if math.isfinite(a.p(3)) else 0
        mode = Px4Mode.from_main_sub(main, sub)
        if mode is None:
            return self._refuse(M.MAV_RESULT_DENIED, f"Unknown mode {main}.{sub}")
        return self.ep.commander.set_mode(mode, self.ep.state)

    def _message_interval(self, a: CommandArgs, link: Link) -> Outcome:
        msg_id, interval = a.p(1), a.p(2)
        if not (math.isfinite(msg_id) and math.isfinite(interval)):
            return Outcome(M.MAV_RESULT_DENIED)
        if not self.ep.telemetry.can_build(int(msg_id)):  # the bridge's ground truth: none
            return Outcome(M.MAV_RESULT_UNSUPPORTED)
        if self.ep.schedule(link).set_rate(int(msg_id), interval, self.ep.state.time):
            return Outcome(M.MAV_RESULT_ACCEPTED)
        return Outcome(M.MAV_RESULT_UNSUPPORTED)

    def _request_message(self, a: CommandArgs, link: Link) -> Outcome:
        msg_id = int(a.p(1)) if math.isfinite(a.p(1)) else -1
        if msg_id in UNSUPPORTED_REQUESTS or not self.ep.telemetry.can_build(msg_id):
            return Outcome(M.MAV_RESULT_UNSUPPORTED)
        self.ep.request_once(msg_id, link)
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _capabilities(self, a: CommandArgs, link: Link) -> Outcome:
        self.ep.request_once(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, link)
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _home(self, a: CommandArgs, link: Link) -> Outcome:
        self.ep.request_once(M.MAVLINK_MSG_ID_HOME_POSITION, link)
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _reposition(self, a: CommandArgs, link: Link) -> Outcome:
        commander = self.ep.commander
        lat, lon = a.latlon()
        alt = a.p(7)
        if a.is_int and a.frame in RELATIVE_FRAMES and math.isfinite(alt):
            alt += commander.home_alt_amsl
        problem = self._beyond(lat, lon, alt)
        speed = a.p(1)  # ground speed; NaN, -1 or 0: the default
        if problem is None and speed > self.ep.backend.params.controller.vel_xy_max:
            problem = f"speed {speed:g} m/s"
        if problem is not None:
            return self._refuse(M.MAV_RESULT_DENIED, f"Reposition denied: {problem}")
        yaw = yaw_ned_to_enu(a.p(4)) if math.isfinite(a.p(4)) else math.nan
        return commander.reposition(self.ep.state, lat, lon, alt, yaw, speed)

    def _beyond(self, lat: float, lon: float, alt_amsl: float) -> str | None:
        """Why a target (NaN: not given) is no place for this vehicle, or None."""
        origin = self.ep.origin
        if math.isinf(alt_amsl) or abs(alt_amsl - origin[2]) > FARTHEST:
            return f"altitude {alt_amsl:g} m"
        if math.isnan(lat):
            return None
        if not (abs(lat) <= 90 and abs(lon) <= 180):
            return f"no such place ({lat:g}, {lon:g})"
        return None  # however far: PX4 takes it too (its geofence, when on, would not)

    def _change_speed(self, a: CommandArgs, link: Link) -> Outcome:
        speed = a.p(2)
        if not math.isfinite(speed) or speed == -1:
            return Outcome(M.MAV_RESULT_ACCEPTED)
        if not 0 < speed <= self.ep.backend.params.controller.vel_xy_max:
            return self._refuse(M.MAV_RESULT_DENIED, f"Speed {speed:g} m/s refused")
        self.ep.commander.nav.speed = speed
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _terminate(self, a: CommandArgs, link: Link) -> Outcome:
        if math.isfinite(a.p(1)) and a.p(1) >= 0.5:
            self.ep.backend.disarm()
            return self.ep.commander.terminate()
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _mission_current(self, a: CommandArgs, link: Link) -> Outcome:
        seq = a.p(1)
        if not math.isfinite(seq):  # no item's number (it reached int() and raised: #25)
            return self._refuse(M.MAV_RESULT_DENIED, f"Mission item {seq:g} does not exist")
        return self.ep.commander.set_mission_current(int(seq), self.ep.state)

    def _mission_start(self, a: CommandArgs, link: Link) -> Outcome:
        nav = self.ep.commander.nav
        first = a.p(1)
        if math.isfinite(first) and first >= 0 and nav.mission:
            nav.mission_seq = min(int(first), len(nav.mission) - 1)
        return self.ep.commander.set_mode(Px4Mode.MISSION, self.ep.state)
