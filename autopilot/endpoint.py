"""The PX4-compatible MAVLink endpoint of a vehicle: messages in, messages out.

`Px4Endpoint` fronts any `VehicleBackend` (the simulated Hummingbird, or the Hummingbird
bridge). It routes every message it receives: commands to `commands.CommandHandlers` (each
answered with a COMMAND_ACK), offboard setpoints to `setpoint_intake.SetpointIntake` (on
their way to the commander), the parameter protocol to `parameters.ParameterProtocol`, the
mission protocol to `mission.MissionTransfer`; and streams telemetry (`telemetry`) at each
link's rates (`streams`). Whoever owns the
loop (`autopilot.host`) calls `poll()` whenever a link has data and `tick()` as the
vehicle's time advances; neither blocks. Malformed input is dropped and counted (SYS_STATUS
errors, a log line), never fatal. docs/px4-compat.md lists the behaviour copied from PX4.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Callable

from autopilot.commander import Commander
from autopilot.commands import CommandArgs, CommandHandlers
from autopilot.lockstep import StampedSetpoints
from autopilot.mission import MissionTransfer
from autopilot.outcomes import EventKind
from autopilot.parameters import ParameterProtocol, ParameterTable
from autopilot.setpoint_intake import SETPOINTS, SetpointIntake
from autopilot.streams import StreamSchedule
from autopilot.telemetry import LinkCounters, TelemetryBuilder
from autopilot.vehicle_backend import GroundTruth, VehicleBackend, VehicleState
from common.mavlink import fastpath
from common.mavlink.dialect import Message, mavlink, saturate
from common.mavlink.links import PEER_MAX, Link
from common.mavlink.px4 import Px4Mode
from common.mavlink.signing import ReplayTable, rejected, sign, stamp_now
from common.mavlink.tlog import RECEIVED, SENT, TlogWriter
from sim.params import SimParams
from sim.setpoint import local_setpoint

__all__ = ["Px4Endpoint"]

log = logging.getLogger("hummingbird.vehicle")
M = mavlink
GREETED_MAX = 256
"""Peers remembered as greeted (more: the memory starts again)."""
READ_ONLY = {
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "TIMESYNC",
    "PING",
}
"""What any ground station may send a vehicle locked to another: it changes nothing."""
IGNORED = (
    "SYSTEM_TIME",
    "REQUEST_DATA_STREAM",
    "MISSION_ACK",
    "RADIO_STATUS",
    "FILE_TRANSFER_PROTOCOL",
)
"""Messages a ground station sends that need no answer here."""
PARAMETERS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")
STATUSTEXT_CHUNK = 50
"""Bytes of text in one STATUSTEXT; a longer text goes in chunks sharing an id."""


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
        gcs_sysid: int | None = None,
        signing_key: bytes | None = None,
        replays: ReplayTable | None = None,
    ) -> None:
        self.backend = backend
        self.links = list(links)
        self.sysid = sysid
        self.gcs_sysid = gcs_sysid
        """Locked to this ground station: what others send that would change anything is
        ignored (counted with the messages for another system); None: anyone commands. With
        signing, the lock is the first signed stream (link id) of that system id."""
        self._gcs_stream: int | None = None
        self.origin = origin
        self.tlog = tlog
        self.encoder = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
        if signing_key is not None:  # packed once for every link: the encoder signs
            sign(self.encoder, signing_key, replays)
        self.commander = Commander(backend.params.commander, origin)
        self.parameters = ParameterProtocol(
            self, ParameterTable(backend.params, {"SYS_AUTOSTART": 4001, "MAV_SYS_ID": sysid})
        )
        self.mission = MissionTransfer(self.commander.set_mission)
        self.commands = CommandHandlers(self)
        self.counters = LinkCounters()
        self.setpoints = SetpointIntake(self)
        self._text_id = 0  # the last long STATUSTEXT's chunk id
        self.telemetry = TelemetryBuilder(
            sysid,
            origin,
            self.commander,
            self.counters,
            battery_cells=backend.params.battery.cells,
            truth=backend.truth if isinstance(backend, GroundTruth) else None,
        )
        self.schedules = {
            id(link): StreamSchedule(i in (onboard or set()), now)
            for i, link in enumerate(self.links)
        }
        self._one_shots: list[tuple[int, Link]] = []
        self._greeted: set[tuple[int, object, int, int]] = set()
        """(link, address, system, component) of every peer whose first heartbeat was
        answered (a ground station restarted with the same ids comes from a new port)."""
        self.state: VehicleState = backend.state()
        self._commander_armed = False
        self.telemetry.setpoint = local_setpoint(pos=self.state.pos_enu, yaw=0.0)
        self._last_complaint = -math.inf
        self._routes: dict[str, Callable[[Message, Link], None]] = {
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_MODE": lambda msg, link: self._on_set_mode(msg),
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
        }
        self._routes.update(dict.fromkeys(SETPOINTS, self.setpoints.receive))
        self._routes.update(dict.fromkeys(PARAMETERS, self.parameters.handle))
        """What each received message goes to (mission messages: the mission protocol)."""

    def serve_stamped(self) -> None:
        """Lockstep: hold setpoints stamped after the vehicle's time until that time."""
        self.setpoints.serve_stamped()

    # -- sending ------------------------------------------------------------------------

    def _log_packet(self, packet: bytes, direction: int) -> None:
        if self.tlog is not None:
            self.tlog.write(packet, direction, self.telemetry.epoch + self.state.time)

    def send(
        self, msg: Message, link: Link | None = None, to: tuple[str, int] | None = None
    ) -> None:
        """Pack and queue on `link` (to its peer `to` alone, if given), or on every link
        (sent by `flush()`); a value beyond its field's range goes as the nearest one it has
        (a vehicle reporting absurd data still reports). Each link numbers its packets in a
        sequence of its own, as each of PX4's MAVLink instances does: a receiver counts a
        gap in it as lost packets, so a message for one link must leave none in another's."""
        stamp_now(self.encoder)
        logged = None
        for ln in self.links if link is None else (link,):
            self.encoder.seq = ln.next_seq()
            try:
                packet = fastpath.pack(msg, self.encoder)
            except struct.error:
                packet = fastpath.pack(saturate(msg), self.encoder)
            ln.queue(packet, to)
            logged = logged or packet
        if logged is not None:
            self._log_packet(logged, SENT)

    def flush(self) -> None:
        """Send everything queued (the loop calls this after every poll and tick)."""
        for link in self.links:
            link.flush()

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT to every link (split into 50-character chunks when longer)."""
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            self.send(M.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._text_id = self._text_id % 65535 + 1  # each long text its own id, 1-65535
        chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
        if len(chunks[-1]) == STATUSTEXT_CHUNK:
            chunks.append(b"")  # a shorter last chunk tells the reader the text is whole
        for seq, chunk in enumerate(chunks):
            self.send(M.MAVLink_statustext_message(severity, chunk, self._text_id, seq))

    def complain(self, text: str) -> None:
        """A bad-input notice, logged and on STATUSTEXT at most once a second (a flood of bad
        bytes must not become a flood of lines); the counters keep the whole count."""
        if self.state.time - self._last_complaint >= 1.0:
            self._last_complaint = self.state.time
            log.warning("%s", text)
            self.statustext(M.MAV_SEVERITY_WARNING, text)

    def request_once(self, msg_id: int, link: Link) -> None:
        """Send message `msg_id` on `link` once, after the ACK of the request."""
        self._one_shots.append((msg_id, link))

    def schedule(self, link: Link) -> StreamSchedule:
        """The telemetry schedule of one link."""
        return self.schedules[id(link)]

    # -- receiving ----------------------------------------------------------------------

    def poll(self) -> int:
        """Read and handle everything waiting on every link; returns messages handled."""
        n = 0
        for link in self.links:
            before, unsigned = link.bad_packets, rejected(link.conn.mav)
            refused = link.peers_refused
            for msg in link.read():
                self._log_packet(msg.get_msgbuf(), RECEIVED)
                self.handle(msg, link)
                n += 1
            if link.bad_packets > before:
                self.counters.bad_packets += link.bad_packets - before
                unsigned = rejected(link.conn.mav) - unsigned
                self.counters.bad_signatures += unsigned
                self.complain(
                    f"{link.name}: rejected {unsigned} unsigned, wrongly signed or replayed"
                    if unsigned
                    else f"{link.name}: dropped {link.bad_packets - before} bad packet(s)"
                )
            if link.peers_refused > refused:
                self.counters.bad_packets += link.peers_refused - refused
                self.complain(f"{link.name}: a peer refused: {PEER_MAX} peers already")
        self.flush()
        return n

    def _for_me(self, msg: Message) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        if ts not in (0, self.sysid) or tc not in (0, 1):
            self.counters.other_system += 1
            return False
        if self.gcs_sysid is not None and msg.get_type() not in READ_ONLY:
            other = msg.get_srcSystem() != self.gcs_sysid
            if not other and getattr(msg, "_signed", False):  # the lock is the signed stream's
                self._gcs_stream = msg._link_id if self._gcs_stream is None else self._gcs_stream
                other = msg._link_id != self._gcs_stream
            if other:
                self.counters.other_system += 1
                self.complain(f"{msg.get_type()} from system {msg.get_srcSystem()} ignored")
                return False
        return True

    def handle(self, msg: Message, link: Link) -> None:
        """Act on one received message."""
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == 1:
            return  # our own packet echoed back
        self.counters.received += 1
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._greet(msg, link)
            return
        if kind in IGNORED or not self._for_me(msg):
            return
        try:
            handler = self._routes.get(kind)
            if handler is not None:
                handler(msg, link)
            elif kind.startswith("MISSION_"):
                self.mission.handle(
                    msg, lambda reply: self.send(reply, link), self.state.time, link
                )
        except Exception:
            # a message no handler foresaw must not stop the vehicle's loop: said, counted
            # (SYS_STATUS errors_count4) and logged whole, so that it gets fixed
            self.counters.faults += 1
            log.exception("%s from %d: not handled", kind, msg.get_srcSystem())
            self.complain(f"{kind}: not handled (a fault, logged)")

    def _greet(self, msg: Message, link: Link) -> None:
        """A peer's first heartbeat gets ours at once, not at the next of our 1 Hz: a ground
        station connects as soon as it is heard (on udpin, our heartbeats before it had
        reached nobody)."""
        address = getattr(msg, "_peer", None)  # a udpin's; None on serial, TCP and udpout
        peer = (id(link), address, msg.get_srcSystem(), msg.get_srcComponent())
        if peer not in self._greeted:
            if len(self._greeted) >= GREETED_MAX:  # a flood of new ports: greet afresh
                self._greeted.clear()
            self._greeted.add(peer)
            self.send(self.telemetry.heartbeat(self.state), link)

    def _on_mission_set_current(self, msg: Message, link: Link) -> None:
        # answered with MISSION_CURRENT (the mission protocol's answer), or why not
        if self.commander.set_mission_current(msg.seq, self.state).ok:
            self.send(self.telemetry.mission_current(self.state), link)
        self._announce()

    def _on_timesync(self, msg: Message, link: Link) -> None:
        if msg.tc1 == 0:
            self.send(M.MAVLink_timesync_message(int(self.state.time * 1e9), msg.ts1), link)

    def _on_ping(self, msg: Message, link: Link) -> None:
        if msg.target_system == 0:
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            self.send(M.MAVLink_ping_message(msg.time_usec, msg.seq, *src), link)

    def _on_command(self, msg: Message, link: Link) -> None:
        args = CommandArgs.from_msg(msg)
        outcome = self.commands.handle(args, link)
        if outcome is None:
            return  # the handler answers later
        self.send(M.MAVLink_command_ack_message(msg.command, outcome.result, 0, 0, *args.src), link)
        self._send_requested()
        self._announce()

    def _on_set_mode(self, msg: Message) -> None:
        # QGroundControl's way: the packed custom mode, no ACK expected (watch the heartbeat)
        mode = Px4Mode.from_custom_mode(msg.custom_mode)
        if mode is None or not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.complain(f"SET_MODE: unknown mode {msg.custom_mode:#x}")
            return
        self.commander.set_mode(mode, self.state)
        self._announce()

    @property
    def stamped(self) -> StampedSetpoints | None:
        """In lockstep (`serve_stamped()`): setpoints stamped ahead of the vehicle's time."""
        return self.setpoints.stamped

    @property
    def setpoints_pending(self) -> int:
        """Setpoints held for a later instant (lockstep), not yet applied or refused."""
        return self.setpoints.pending

    def apply_params(self, params: SimParams) -> None:
        """New parameters for the vehicle and the commander (a PARAM_SET taken)."""
        self.backend.update_params(params)
        self.commander.set_params(params.commander)

    # -- the tick -----------------------------------------------------------------------

    @property
    def now_ms(self) -> int:
        """The vehicle's time [ms since boot], as setpoints are stamped."""
        return round(self.state.time * 1000)

    def _announce(self) -> None:
        """Send what the commander has to say (state changes, refusals, mission reports)."""
        for ev in self.commander.events:
            if ev.kind == EventKind.REACHED:
                self.send(M.MAVLink_mission_item_reached_message(ev.seq))
            elif ev.kind == EventKind.CURRENT:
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
        self.setpoints.apply_due()
        armed, sp = self.commander.update(st)
        why = self.backend.take_release()  # every tick: a stale reason must not stop an arm
        if armed:
            if why:  # a real vehicle did not start, or let go to its R/C pilot
                self.commander.release(st, why)
                armed = False
            elif not st.armed or not self._commander_armed:
                self.backend.arm()  # a new arm, or motors not turning (yet): ask (again)
        # act on the commander's own change only: motors it did not start (a bridge
        # restarted in flight) are not stopped behind the pilot's back
        if self._commander_armed and not armed:
            if self.commander.released:
                self.backend.release()
            else:
                self.backend.disarm()
        self._commander_armed = armed
        self.backend.set_setpoint(sp)
        self.telemetry.setpoint = sp
        self.mission.tick(st.time)
        self._announce()
        self._say_full_counters(st)
        self.parameters.watch_flight(armed, self.commander.actions.taken)
        for link in self.links:
            for msg_id in self.schedule(link).due(st.time):
                self._send_telemetry(msg_id, st, link)
        self._send_requested()
        if flush:
            self.flush()

    def _say_full_counters(self, st: VehicleState) -> None:
        for name in self.counters.newly_full(st.link_errors):
            text = f"{name} past 65535: the log has the count"  # one chunk
            log.warning("%s", text)
            self.statustext(M.MAV_SEVERITY_WARNING, text)

    def _send_requested(self) -> None:
        """Messages asked for with REQUEST_MESSAGE and friends, after their ACK."""
        while self._one_shots:
            msg_id, link = self._one_shots.pop(0)
            self._send_telemetry(msg_id, self.state, link)

    def _send_telemetry(self, msg_id: int, st: VehicleState, link: Link) -> None:
        try:
            msg = self.telemetry.build(msg_id, st)
        except (ValueError, OverflowError) as exc:  # an integer field of NaN or infinity
            self.complain(f"message {msg_id} not sent: {exc}")
            return
        self.send(msg, link)

    def fastest_interval_ms(self) -> int:
        """The shortest stream interval of any link [ms]."""
        intervals = [min(s.interval.values(), default=1.0) for s in self.schedules.values()]
        return int(min(intervals, default=1.0) * 1000)

    def close(self) -> None:
        """Close links and log (saying what became of the offboard setpoints, and the
        whole error counts, which SYS_STATUS caps at 65535)."""
        self.setpoints.log_summary()
        counts = self.counters.reported(self.state.link_errors)
        if any(counts.values()):
            log.info("link errors: %s", ", ".join(f"{k} {v}" for k, v in counts.items()))
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()
