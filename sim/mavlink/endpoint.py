"""The PX4-compatible MAVLink endpoint of a vehicle: messages in, messages out.

`Px4Endpoint` fronts any `VehicleBackend` (the simulated Hummingbird, or the Hummingbird
bridge). It answers every COMMAND_LONG and COMMAND_INT with a COMMAND_ACK, runs the parameter
and mission protocols, turns offboard setpoints into the model's frames (world ENU) and hands
them to the commander, and streams telemetry at each link's rates. Whoever owns the loop
calls `poll()` whenever a link has data and `tick()` as the vehicle's time advances; neither
blocks. Malformed input is dropped and counted (SYS_STATUS errors, a log line), never fatal.
See ../shared/docs/px4-mavlink-conformance.md for the behaviour copied from PX4.
"""

from __future__ import annotations

import heapq
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from common.frames import (
    geodetic_to_local,
    ned_to_enu,
    quat_ned_frd_to_enu_flu,
    rates_frd_to_flu,
    yaw_ned_to_enu,
)
from common.mavlink.dialect import mavlink
from common.mavlink.links import Link
from common.mavlink.px4 import FORCE_MAGIC, Px4Mode
from common.mavlink.tlog import RECEIVED, SENT, TlogWriter
from sim.mavlink.backend import VehicleBackend, VehicleState
from sim.mavlink.commander import Commander, Event, Outcome, Severity
from sim.mavlink.mission import MissionTransfer
from sim.mavlink.parameters import ParameterTable
from sim.mavlink.telemetry import LinkCounters, StreamSchedule, TelemetryBuilder
from sim.setpoint import attitude_setpoint, local_setpoint, rates_setpoint

__all__ = ["CommandArgs", "Px4Endpoint"]

log = logging.getLogger("hummingbird.vehicle")
M = mavlink
MAX_POSITION = 10_000.0  # [m]: farther is absurd for this vehicle
MAX_SPEED = 50.0  # [m/s]
MAX_ACCEL = 50.0  # [m/s^2]
UNSUPPORTED_REQUESTS = {300, 395, 397, 435}  # PROTOCOL_VERSION, COMPONENT_*, AVAILABLE_MODES


@dataclass(frozen=True)
class CommandArgs:
    """A COMMAND_LONG or COMMAND_INT, uniformly (for COMMAND_INT, x and y are degrees e7)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    is_int: bool
    frame: int
    src: tuple[int, int]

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


class Px4Endpoint:
    """One vehicle's MAVLink side: links, protocols, commander, telemetry."""

    def __init__(
        self,
        backend: VehicleBackend,
        links: list[Link],
        *,
        sysid: int = 1,
        origin: tuple[float, float, float] = (31.0252, 121.4337, 5.0),
        onboard: set[int] | None = None,
        tlog: TlogWriter | None = None,
        now: float = 0.0,
    ) -> None:
        self.backend = backend
        self.links = list(links)
        self.sysid = sysid
        self.origin = origin
        self.tlog = tlog
        self.encoder = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.commander = Commander(backend.params.commander, origin)
        self.table = ParameterTable(backend.params, {"SYS_AUTOSTART": 4001, "MAV_SYS_ID": sysid})
        self.mission = MissionTransfer(self.commander.set_mission)
        self.counters = LinkCounters()
        self.telemetry = TelemetryBuilder(
            sysid, origin, self.commander, self.counters, battery_cells=backend.params.battery.cells
        )
        self.schedules = {
            id(link): StreamSchedule(i in (onboard or set()), now)
            for i, link in enumerate(self.links)
        }
        self.extra_commands: dict[int, Handler] = {}
        self._pending_one_shots: list[tuple[int, Link]] = []
        self.scheduled_setpoints = False
        """In lockstep: a setpoint stamped (time_boot_ms) ahead of the vehicle's time waits
        for that time, so a client may send several ahead of one grant."""
        self._scheduled: list = []
        self._arrivals = 0
        self.state: VehicleState = backend.state()
        self._commander_armed = False
        self.telemetry.setpoint = local_setpoint(pos=self.state.pos_enu, yaw=0.0)
        self._last_complaint = -math.inf
        self._commands: dict[int, Handler] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            M.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            M.MAV_CMD_NAV_LAND: lambda a, ln: self.commander.land(self.state),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda a, ln: self.commander.rtl(self.state),
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._cmd_home,
            M.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._cmd_change_speed,
            M.MAV_CMD_DO_FLIGHTTERMINATION: self._cmd_terminate,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: lambda a, ln: self.commander.set_mission_current(
                int(a.p(1)), self.state
            ),
            M.MAV_CMD_MISSION_START: self._cmd_mission_start,
        }

    # -- sending ------------------------------------------------------------------------

    def _log_packet(self, packet: bytes, direction: int) -> None:
        if self.tlog is not None:
            self.tlog.write(packet, direction, self.telemetry.epoch + self.state.time)

    def send(self, msg: object, link: Link | None = None) -> None:
        """Pack once and queue on `link`, or on every link (sent by `flush()`)."""
        packet = msg.pack(self.encoder)
        for ln in self.links if link is None else (link,):
            ln.queue(packet)
        self._log_packet(packet, SENT)

    def flush(self) -> None:
        """Send everything queued (the loop calls this after every poll and tick)."""
        for link in self.links:
            link.flush()

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT to every link (split into 50-character chunks when longer)."""
        data = text.encode("utf-8", "replace")
        if len(data) <= 50:
            self.send(M.MAVLink_statustext_message(severity, data, 0, 0))
            return
        chunk_id = (hash(text) & 0xFFFE) + 1
        chunks = [data[i : i + 50] for i in range(0, len(data), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")  # a shorter last chunk tells the reader the text is whole
        for seq, chunk in enumerate(chunks):
            self.send(M.MAVLink_statustext_message(severity, chunk, chunk_id, seq))

    def complain(self, text: str) -> None:
        """A bad-input notice: logged, and on STATUSTEXT at most once a second."""
        log.warning("%s", text)
        if self.state.time - self._last_complaint >= 1.0:
            self._last_complaint = self.state.time
            self.statustext(M.MAV_SEVERITY_WARNING, text)

    # -- receiving ----------------------------------------------------------------------

    def poll(self) -> int:
        """Read and handle everything waiting on every link; returns messages handled."""
        n = 0
        for link in self.links:
            before = link.bad_packets
            for msg in link.read():
                self._log_packet(msg.get_msgbuf(), RECEIVED)
                self.handle(msg, link)
                n += 1
            if link.bad_packets > before:
                self.counters.bad_packets += link.bad_packets - before
                self.complain(f"{link.name}: dropped {link.bad_packets - before} bad packet(s)")
        self.flush()
        return n

    def _for_me(self, msg: object) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        if ts not in (0, self.sysid) or tc not in (0, 1):
            self.counters.other_system += 1
            return False
        return True

    def handle(self, msg: object, link: Link) -> None:
        """Act on one received message."""
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == 1:
            return  # our own packet echoed back
        self.counters.received += 1
        kind = msg.get_type()
        if kind in (
            "HEARTBEAT",
            "SYSTEM_TIME",
            "REQUEST_DATA_STREAM",
            "MISSION_ACK",
            "RADIO_STATUS",
            "FILE_TRANSFER_PROTOCOL",
        ):
            return
        if not self._for_me(msg):
            return
        handler = {
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_MODE": self._on_set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_setpoint,
            "SET_ATTITUDE_TARGET": self._on_setpoint,
            "PARAM_REQUEST_LIST": self._on_param_list,
            "PARAM_REQUEST_READ": self._on_param_read,
            "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
            "MISSION_SET_CURRENT": lambda m, ln: self.commander.set_mission_current(
                m.seq, self.state
            ),
        }.get(kind)
        if handler is not None:
            handler(msg, link)
        elif kind.startswith("MISSION_"):
            self.mission.handle(msg, lambda reply: self.send(reply, link), self.state.time)

    # -- commands -----------------------------------------------------------------------

    def _on_command(self, msg: object, link: Link) -> None:
        is_int = msg.get_type() == "COMMAND_INT"
        if is_int:
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                float(msg.x),
                float(msg.y),
                msg.z,
            )
            frame = msg.frame
        else:
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                msg.param5,
                msg.param6,
                msg.param7,
            )
            frame = M.MAV_FRAME_GLOBAL
        args = CommandArgs(
            msg.command, params, is_int, frame, (msg.get_srcSystem(), msg.get_srcComponent())
        )
        handler = self._commands.get(msg.command) or self.extra_commands.get(msg.command)
        outcome = Outcome(M.MAV_RESULT_UNSUPPORTED) if handler is None else handler(args, link)
        if outcome is None:
            return  # the handler answers later
        self.send(
            M.MAVLink_command_ack_message(
                msg.command, outcome.result, 0, 0, args.src[0], args.src[1]
            ),
            link,
        )
        self._send_requested()
        self._announce()

    def _cmd_arm(self, a: CommandArgs, link: Link) -> Outcome:
        force = round(a.p(2)) == FORCE_MAGIC if math.isfinite(a.p(2)) else False
        if a.p(1) >= 0.5:
            return self.commander.arm(self.state, force)
        if force:
            self.backend.disarm()  # a kill acts even on motors the commander did not start
        return self.commander.disarm(self.state, force)

    def _cmd_takeoff(self, a: CommandArgs, link: Link) -> Outcome:
        return self.commander.takeoff(self.state, a.p(7))

    def _cmd_set_mode(self, a: CommandArgs, link: Link) -> Outcome:
        if not (math.isfinite(a.p(1)) and int(a.p(1)) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return self._refuse(M.MAV_RESULT_DENIED, "Mode change denied: PX4 modes only")
        main = int(a.p(2)) if math.isfinite(a.p(2)) else -1
        sub = int(a.p(3)) if math.isfinite(a.p(3)) else 0
        mode = Px4Mode.from_main_sub(main, sub)
        if mode is None:
            return self._refuse(M.MAV_RESULT_DENIED, f"Unknown mode {main}.{sub}")
        return self.commander.set_mode(mode, self.state)

    def _refuse(self, result: int, text: str) -> Outcome:
        self.commander.events.append(Event(Severity.CRITICAL, text))
        return Outcome(result, text)

    def _schedule(self, link: Link) -> StreamSchedule:
        return self.schedules[id(link)]

    def _cmd_message_interval(self, a: CommandArgs, link: Link) -> Outcome:
        msg_id, interval = a.p(1), a.p(2)
        if not (math.isfinite(msg_id) and math.isfinite(interval)):
            return Outcome(M.MAV_RESULT_DENIED)
        if self._schedule(link).set_rate(int(msg_id), interval, self.state.time):
            return Outcome(M.MAV_RESULT_ACCEPTED)
        return Outcome(M.MAV_RESULT_UNSUPPORTED)

    def _cmd_request_message(self, a: CommandArgs, link: Link) -> Outcome:
        msg_id = int(a.p(1)) if math.isfinite(a.p(1)) else -1
        if msg_id in UNSUPPORTED_REQUESTS or not self.telemetry.can_build(msg_id):
            return Outcome(M.MAV_RESULT_UNSUPPORTED)
        self._pending_one_shots.append((msg_id, link))
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _cmd_capabilities(self, a: CommandArgs, link: Link) -> Outcome:
        self._pending_one_shots.append((M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, link))
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _cmd_home(self, a: CommandArgs, link: Link) -> Outcome:
        self._pending_one_shots.append((M.MAVLINK_MSG_ID_HOME_POSITION, link))
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _cmd_reposition(self, a: CommandArgs, link: Link) -> Outcome:
        lat, lon = a.latlon()
        alt = a.p(7)
        if (
            a.is_int
            and a.frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            and math.isfinite(alt)
        ):
            alt += self.commander.home_alt_amsl
        yaw = yaw_ned_to_enu(a.p(4)) if math.isfinite(a.p(4)) else math.nan
        return self.commander.reposition(self.state, lat, lon, alt, yaw, a.p(1))

    def _cmd_change_speed(self, a: CommandArgs, link: Link) -> Outcome:
        speed = a.p(2)
        if not math.isfinite(speed) or speed == -1:
            return Outcome(M.MAV_RESULT_ACCEPTED)
        if not 0 < speed <= self.backend.params.controller.vel_xy_max:
            return self._refuse(M.MAV_RESULT_DENIED, f"Speed {speed:g} m/s refused")
        self.commander.nav.speed = speed
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _cmd_terminate(self, a: CommandArgs, link: Link) -> Outcome:
        if math.isfinite(a.p(1)) and a.p(1) >= 0.5:
            self.backend.disarm()
            return self.commander.terminate()
        return Outcome(M.MAV_RESULT_ACCEPTED)

    def _cmd_mission_start(self, a: CommandArgs, link: Link) -> Outcome:
        first = a.p(1)
        if math.isfinite(first) and first >= 0 and self.commander.nav.mission:
            self.commander.nav.mission_seq = min(int(first), len(self.commander.nav.mission) - 1)
        return self.commander.set_mode(Px4Mode.MISSION, self.state)

    def _on_set_mode(self, msg: object, link: Link) -> None:
        # QGroundControl's way: the packed custom mode, no ACK expected (watch the heartbeat)
        mode = Px4Mode.from_custom_mode(msg.custom_mode)
        if mode is None or not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.complain(f"SET_MODE: unknown mode {msg.custom_mode:#x}")
            return
        self.commander.set_mode(mode, self.state)
        self._announce()

    # -- offboard setpoints -------------------------------------------------------------

    def _bad_setpoint(self, kind: str, why: str) -> None:
        self.counters.refused += 1
        self.complain(f"{kind} {why}")

    def _on_setpoint(self, msg: object, link: Link) -> None:
        """An offboard setpoint: at once, or in lockstep at the time it is stamped with."""
        if self.scheduled_setpoints and msg.time_boot_ms > round(self.state.time * 1000):
            heapq.heappush(self._scheduled, (msg.time_boot_ms, self._arrivals, msg, link))
            self._arrivals += 1
            return
        self._apply_setpoint(msg, link)

    def _apply_setpoint(self, msg: object, link: Link) -> None:
        {
            "SET_POSITION_TARGET_LOCAL_NED": self._on_local_target,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_global_target,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
        }[msg.get_type()](msg, link)

    def next_scheduled_ms(self) -> int | None:
        """When the next stamped setpoint takes effect [ms of vehicle time], if any."""
        return self._scheduled[0][0] if self._scheduled else None

    def apply_due_setpoints(self) -> None:
        """Apply the stamped setpoints whose time has come (lockstep)."""
        now_ms = round(self.state.time * 1000)
        while self._scheduled and self._scheduled[0][0] <= now_ms:
            _, _, msg, link = heapq.heappop(self._scheduled)
            self._apply_setpoint(msg, link)

    def _on_local_target(self, msg: object, link: Link) -> None:
        sp = self.decode_local_target(msg)
        if isinstance(sp, str):
            self._bad_setpoint("SET_POSITION_TARGET_LOCAL_NED", sp)
            return
        self.commander.offboard_input(sp, self.state.time)

    def decode_local_target(self, msg: object) -> np.ndarray | str:
        """SET_POSITION_TARGET_LOCAL_NED as a world-ENU setpoint, or why it is refused."""
        frame = msg.coordinate_frame
        if frame not in (
            M.MAV_FRAME_LOCAL_NED,
            M.MAV_FRAME_LOCAL_OFFSET_NED,
            M.MAV_FRAME_BODY_NED,
            M.MAV_FRAME_BODY_OFFSET_NED,
        ):
            return f"coordinate frame {frame} unsupported"
        vectors = self._masked_vectors(msg, (msg.x, msg.y, msg.z))
        if isinstance(vectors, str):
            return vectors
        pos, vel, acc = vectors
        st = self.state
        if frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED):
            heading = math.pi / 2 - st.euler_enu[2]  # yaw in NED
            c, s = math.cos(heading), math.sin(heading)
            pos, vel, acc = (
                [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]] for v in (pos, vel, acc)
            )
        pos_enu = ned_to_enu(pos)
        if frame != M.MAV_FRAME_LOCAL_NED:  # offsets from where the vehicle is
            pos_enu = pos_enu + st.pos_enu  # (NaN stays NaN: not set)
        return local_setpoint(pos_enu, ned_to_enu(vel), ned_to_enu(acc), *self._yaw_fields(msg))

    @staticmethod
    def _masked_vectors(
        msg: object, xyz: tuple[float, float, float]
    ) -> tuple[list[float], list[float], list[float]] | str:
        """(pos, vel, acc) NED with ignored fields NaN, or why the message is refused."""
        mask = msg.type_mask
        groups = (
            (xyz, (1, 2, 4), MAX_POSITION),
            ((msg.vx, msg.vy, msg.vz), (8, 16, 32), MAX_SPEED),
            ((msg.afx, msg.afy, msg.afz), (64, 128, 256), MAX_ACCEL),
        )
        out = []
        used = False
        for values, bits, limit in groups:
            v = [math.nan, math.nan, math.nan]
            for i in range(3):
                if not mask & bits[i]:
                    x = float(values[i])
                    if not math.isfinite(x):
                        return "has NaN or infinite values in used fields"
                    if abs(x) > limit:
                        return f"has absurd values ({abs(x):g} > {limit:g})"
                    v[i] = x
                    used = True
            out.append(v)
        if not used:
            return "ignores position, velocity and acceleration: invalid"
        if mask & 512 and any(math.isfinite(a) for a in out[2]):
            return "asks for force: not supported"
        return out[0], out[1], out[2]

    @staticmethod
    def _yaw_fields(msg: object) -> tuple[float | None, float | None]:
        mask = msg.type_mask
        yaw = None
        rate = None
        if not mask & 1024 and math.isfinite(msg.yaw) and abs(msg.yaw) <= 4 * math.pi:
            yaw = yaw_ned_to_enu(msg.yaw)
        if not mask & 2048 and math.isfinite(msg.yaw_rate) and abs(msg.yaw_rate) < 20:
            rate = -msg.yaw_rate
        return yaw, rate

    def _on_global_target(self, msg: object, link: Link) -> None:
        frame = msg.coordinate_frame
        if frame not in (
            M.MAV_FRAME_GLOBAL_INT,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
        ):
            self._bad_setpoint("SET_POSITION_TARGET_GLOBAL_INT", f"frame {frame} unsupported")
            return
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        alt = msg.alt + (0.0 if frame == M.MAV_FRAME_GLOBAL_INT else self.commander.home_alt_amsl)
        vectors = self._masked_vectors(msg, (0.0, 0.0, 0.0))
        if isinstance(vectors, str) or not (
            abs(lat) <= 90 and abs(lon) <= 180 and math.isfinite(alt)
        ):
            why = vectors if isinstance(vectors, str) else "has invalid coordinates"
            self._bad_setpoint("SET_POSITION_TARGET_GLOBAL_INT", why)
            return
        _, vel, acc = vectors
        pos = geodetic_to_local(lat, lon, alt, self.origin)
        if np.linalg.norm(pos) > MAX_POSITION:
            self._bad_setpoint("SET_POSITION_TARGET_GLOBAL_INT", "is too far from home")
            return
        for i, bit in enumerate((1, 2, 4)):
            if msg.type_mask & bit:
                pos[i] = math.nan
        sp = local_setpoint(pos, ned_to_enu(vel), ned_to_enu(acc), *self._yaw_fields(msg))
        self.commander.offboard_input(sp, self.state.time)

    def _on_attitude_target(self, msg: object, link: Link) -> None:
        mask = msg.type_mask
        if mask & 64 or not (math.isfinite(msg.thrust) and 0.0 <= msg.thrust <= 1.0):
            self._bad_setpoint("SET_ATTITUDE_TARGET", "needs a thrust between 0 and 1")
            return
        if not mask & 128:
            q = np.array(msg.q, dtype=float)
            if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 0.05:
                self._bad_setpoint("SET_ATTITUDE_TARGET", "has no unit quaternion")
                return
            sp = attitude_setpoint(quat_ned_frd_to_enu_flu(q), msg.thrust)
        else:
            rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate])
            rates[[bool(mask & b) for b in (1, 2, 4)]] = 0.0
            if not np.all(np.isfinite(rates)) or np.any(np.abs(rates) > 20.0):
                self._bad_setpoint("SET_ATTITUDE_TARGET", "has invalid body rates")
                return
            sp = rates_setpoint(rates_frd_to_flu(rates), msg.thrust)
        self.commander.offboard_input(sp, self.state.time)

    # -- parameters ---------------------------------------------------------------------

    def _on_param_list(self, msg: object, link: Link) -> None:
        for i in range(len(self.table)):
            self.send(self.table.message(i), link)

    def _on_param_read(self, msg: object, link: Link) -> None:
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(self.table) else None
        else:
            index = self.table.index(_param_name(msg.param_id))
        if index is None:
            self.complain(f"PARAM_REQUEST_READ: no parameter {_param_name(msg.param_id)!r}")
            return
        self.send(self.table.message(index), link)

    def _on_param_set(self, msg: object, link: Link) -> None:
        name = _param_name(msg.param_id)
        index = self.table.index(name)
        new, why = self.table.set(name, msg.param_value, msg.param_type)
        if new is None:
            self.counters.refused += 1
            self.statustext(M.MAV_SEVERITY_WARNING, f"Parameter {why}")
            if index is not None:
                self.send(self.table.message(index))  # the old value, as PX4 echoes it
            return
        self.backend.update_params(new)
        self.table.params = new
        self.commander.set_params(new.commander)
        self.send(self.table.message(index))
        log.info("parameter %s set to %s", name, self.table.value(self.table.entries[index]))

    # -- time ---------------------------------------------------------------------------

    def _on_timesync(self, msg: object, link: Link) -> None:
        if msg.tc1 == 0:
            self.send(M.MAVLink_timesync_message(int(self.state.time * 1e9), msg.ts1), link)

    def _on_ping(self, msg: object, link: Link) -> None:
        if msg.target_system == 0:
            self.send(
                M.MAVLink_ping_message(
                    msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                ),
                link,
            )

    # -- the tick -----------------------------------------------------------------------

    def _announce(self) -> None:
        """Send what the commander has to say (state changes, refusals, mission reports)."""
        for ev in self.commander.events:
            if ev.kind == "reached":
                self.send(M.MAVLink_mission_item_reached_message(ev.seq))
            elif ev.kind == "current":
                self.send(self.telemetry.mission_current(self.state))
            else:
                self.statustext(int(ev.severity), ev.text)
                log.info("%s", ev.text)
        self.commander.events.clear()

    def refresh(self) -> VehicleState:
        """Take a fresh snapshot of the vehicle."""
        self.state = self.backend.state()
        return self.state

    def tick(self, flush: bool = True) -> None:
        """Run the commander on the current state and queue what is due; send it unless
        `flush` is False (in lockstep the server sends once per grant)."""
        st = self.refresh()
        if self._scheduled:
            self.apply_due_setpoints()
        armed, sp = self.commander.update(st)
        if armed and not st.armed:  # wanted on, not turning (yet): ask (again)
            why = self.backend.take_refusal()
            if why:  # a real vehicle's motors did not start: say so, and disarm
                self.commander.disarm(st, force=True, why=why)
                armed = False
            else:
                self.backend.arm()
        # disarm on the commander's own change only: motors it did not start (a bridge
        # restarted in flight) are not stopped behind the pilot's back
        if self._commander_armed and not armed:
            self.backend.disarm()
        self._commander_armed = armed
        self.backend.set_setpoint(sp)
        self.telemetry.setpoint = sp
        self.mission.tick(st.time)
        self._announce()
        for link in self.links:
            for msg_id in self._schedule(link).due(st.time):
                self.send(self.telemetry.build(msg_id, st), link)
        self._send_requested()
        if flush:
            self.flush()

    def _send_requested(self) -> None:
        """Messages asked for with REQUEST_MESSAGE and friends, after their ACK."""
        while self._pending_one_shots:
            msg_id, link = self._pending_one_shots.pop(0)
            self.send(self.telemetry.build(msg_id, self.state), link)

    def next_due(self) -> float:
        """The earliest vehicle time at which a stream message is due."""
        return min((s.earliest() for s in self.schedules.values()), default=math.inf)

    def fastest_interval_ms(self) -> int:
        """The shortest stream interval of any link [ms]."""
        return int(
            min(
                (min(s.interval.values(), default=1.0) for s in self.schedules.values()),
                default=1.0,
            )
            * 1000
        )

    def close(self) -> None:
        """Close links and log."""
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\0", 1)[0]
