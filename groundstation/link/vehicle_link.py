"""The ground station's MAVLink link to one vehicle: discovery, heartbeat, link quality,
reconnection, and typed commands that wait for their acknowledgement.

`VehicleLink` owns a reader thread that parses everything the vehicle sends, keeps
`telemetry` (the latest state, world ENU) up to date, answers waiters, and every second of
wall time sends the ground station's HEARTBEAT, a TIMESYNC (round-trip latency) and checks
for a lost link (no vehicle heartbeat for `HEARTBEAT_TIMEOUT` s). Serial and TCP links are
reopened with back-off after an error. Commands (`arm`, `takeoff`, `set_mode`, `set_rate`,
...) are blocking calls, safe from any thread: retried when an ACK is lost, and raising
`CommandError` with the vehicle's own reason (its STATUSTEXT) when refused. Every message
in and out goes to the tlog when one is given.

Time: `clock` (a `groundstation.flight.clock` clock, wired in by the session) stamps what arrives;
in lockstep it is the vehicle's time, so the same flight gives the same log. `wall` (monotonic
seconds, injectable so that tests drive it) paces the heartbeat and TIMESYNC and times the
link's loss; waiting for an answer is a timeout on an event, never a sleep.

Why one module of 460 lines: the connection, its reader thread, its housekeeping and the
waiters that commands block on are one object's state; the parameter protocol is
`groundstation.link.param_client`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

from common.mavlink.dialect import Message, Severity, mavlink
from common.mavlink.impair import Impairment
from common.mavlink.links import Link, LinkError, parse_link
from common.mavlink.px4 import FORCE_MAGIC, Px4Mode
from common.mavlink.signing import stamp_now
from common.mavlink.tlog import RECEIVED, SENT, TlogWriter
from groundstation.link.telemetry import StatusText, VehicleTelemetry

if TYPE_CHECKING:
    from groundstation.flight.clock import Clock

__all__ = ["CommandError", "LinkError", "LinkLost", "LinkState", "LinkStatus", "VehicleLink"]

log = logging.getLogger("hummingbird.link")
M = mavlink

HEARTBEAT_TIMEOUT = 3.0
"""Seconds without a vehicle heartbeat before the link counts as lost (MAVSDK uses 3 s)."""
COMMAND_TIMEOUT = 1.0
COMMAND_RETRIES = 5
"""6 tries: on a radio losing a tenth each way, a chance of 5e-5 that none is answered (4,
as MAVSDK and QGroundControl try: 1e-3); the confirmation field tells the vehicle a try is
a repeat, and this vehicle's commands do nothing more when repeated."""
REQUEST_RETRIES = 8
"""Asking for a rate or a message changes nothing if done twice: 9 tries leave a chance of
3e-7 that none is answered."""
REASON_WAIT = 0.3
"""After a refusal, how long to wait for the STATUSTEXT that says why [s of wall time]."""
KILL_REPEAT = 0.5
"""[s of wall time] A kill not yet seen in the heartbeat is sent again this often: a radio
dropout can swallow the three copies sent at once."""
KILL_CONFIRM = 3.0
"""[s of wall time] How long `confirm_kill` waits for a heartbeat saying disarmed (the
vehicle beats at 1 Hz)."""
RESULT_NAMES = {
    M.MAV_RESULT_ACCEPTED: "accepted",
    M.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
    M.MAV_RESULT_DENIED: "denied",
    M.MAV_RESULT_UNSUPPORTED: "unsupported",
    M.MAV_RESULT_FAILED: "failed",
    M.MAV_RESULT_IN_PROGRESS: "in progress",
}


class LinkState(Enum):
    """Where the link stands."""

    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"


class LinkLost(Exception):
    """The vehicle stopped answering."""


class CommandError(Exception):
    """A command was refused (with the vehicle's reason) or never acknowledged."""

    def __init__(self, what: str, result: int | None, reason: str = "") -> None:
        verdict = "no answer" if result is None else RESULT_NAMES.get(result, str(result))
        super().__init__(f"{what}: {verdict}" + (f" ({reason})" if reason else ""))
        self.what = what
        self.result = result
        self.reason = reason


@dataclass(frozen=True)
class LinkStatus:
    """Link quality, for the operator."""

    state: LinkState
    target: tuple[int, int] | None
    received: int
    lost: int
    loss: float  # fraction of packets lost, recent window
    rtt_ms: float  # TIMESYNC round trip (NaN until measured)
    heartbeat_age: float  # seconds since the vehicle's last heartbeat (wall)
    url: str


class _Waiter:
    def __init__(self, match: Callable[[Message], bool]) -> None:
        self.match = match
        self.event = threading.Event()
        self.msg = None


class VehicleLink:
    """A MAVLink connection to one vehicle, with its reader thread."""

    def __init__(
        self,
        url: str,
        *,
        sysid: int = 255,
        compid: int = 190,
        tlog: TlogWriter | None = None,
        target_system: int | None = None,
        wall: Callable[[], float] = time.monotonic,
        signing_key: bytes | None = None,
        impairment: Impairment | None = None,
    ) -> None:
        self.spec = parse_link(url)
        self._wall = wall
        self._signing_key = signing_key
        self._impairment = impairment
        self._link = Link(self.spec, sysid, compid, signing_key, impairment)
        self.sysid, self.compid = sysid, compid
        self.tlog = tlog
        self.telemetry = VehicleTelemetry()
        self.clock: Clock | None = None
        """The flight clock (`groundstation.flight.clock.session_clock`); wall time until set."""
        self._want_target = target_system
        self.target: tuple[int, int] | None = None
        self.state = LinkState.CONNECTING
        self._send_lock = threading.Lock()
        self._waiters: list[_Waiter] = []
        self._waiters_lock = threading.Lock()
        self._listeners: tuple[Callable[[object], None], ...] = ()
        self._texts = threading.Condition()  # notified on every STATUSTEXT
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._last_heartbeat = -math.inf
        self._last_housekeeping = -math.inf
        self._seq: dict[tuple[int, int], int] = {}
        self._window: deque = deque(maxlen=500)  # 1 received, 0 lost
        self.kills = 0
        """Kills sent: an arm whose ACK came after one may have been answered by the kill's
        (both are MAV_CMD_COMPONENT_ARM_DISARM)."""
        self.received = 0
        self.lost = 0
        self.rtt_ms = math.nan
        self._reopen_delay = 0.5
        self._thread = threading.Thread(target=self._run, name="mavlink link", daemon=True)
        self._thread.start()

    # -- life cycle ---------------------------------------------------------------------

    def close(self) -> None:
        """Stop the reader and close the connection (the tlog is the owner's)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)
        self._link.close()

    def wait_connected(self, timeout: float) -> tuple[int, int]:
        """Wait (wall time) for the vehicle's first heartbeat; returns (sysid, compid)."""
        if not self._connected.wait(timeout):
            raise LinkLost(f"no vehicle heartbeat on {self.spec.url} within {timeout:g} s")
        return self.vehicle_id()

    def status(self) -> LinkStatus:
        """Link quality now."""
        window = list(self._window)
        loss = 1.0 - sum(window) / len(window) if window else 0.0
        return LinkStatus(
            self.state,
            self.target,
            self.received,
            self.lost,
            loss,
            self.rtt_ms,
            self._wall() - self._last_heartbeat,
            self.spec.url,
        )

    def add_listener(self, callback: Callable[[object], None]) -> None:
        """Call `callback(item)` on the reader thread for every new Position, StatusText or
        COMMAND_ACK (keep it short: it holds up the reader)."""
        self._listeners = (*self._listeners, callback)

    def remove_listener(self, callback: Callable[[object], None]) -> None:
        """Stop calling `callback`."""
        self._listeners = tuple(cb for cb in self._listeners if cb != callback)

    # -- sending ------------------------------------------------------------------------

    def send(self, msg: Message, flush: bool = True) -> None:
        """Send one message (thread-safe); logged. With `flush` False it waits for the next
        send, so that several go in one datagram (the setpoints of a lockstep grant: the
        vehicle wakes once for them all); on an impaired link each goes alone, as before."""
        with self._send_lock:
            stamp_now(self._link.conn.mav)
            packet = msg.pack(self._link.conn.mav)
            if self._link.impaired is not None:
                self._link.write(packet)
            else:
                self._link.queue(packet)
                if flush:
                    self._link.flush()
        if self.tlog is not None:
            self.tlog.write(packet, SENT, self._unix_now())

    def flush(self) -> None:
        """Send what `send(..., flush=False)` left waiting."""
        with self._send_lock:
            self._link.flush()

    def _unix_now(self) -> float | None:
        clock = self.clock
        return clock.unix(clock.now()) if clock is not None else None

    # -- the reader thread --------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._link.fileno()], [], [], 0.05)
                if ready:
                    for msg in self._link.read():
                        self._handle(msg)
            except (OSError, ValueError) as exc:
                self._reopen(exc)
            self._housekeeping()

    def _reopen(self, exc: Exception) -> None:
        if self.spec.kind.startswith("udp"):
            return
        log.warning("link %s: %s; reopening in %.1f s", self.spec.url, exc, self._reopen_delay)
        self._set_state(LinkState.LOST)
        self._stop.wait(self._reopen_delay)
        self._reopen_delay = min(self._reopen_delay * 2, 8.0)
        with contextlib.suppress(Exception):
            self._link.close()
        try:
            self._link = Link(
                self.spec, self.sysid, self.compid, self._signing_key, self._impairment
            )
            self._reopen_delay = 0.5
        except LinkError as err:
            log.warning("%s", err)

    def _set_state(self, state: LinkState) -> None:
        if state != self.state:
            self.state = state
            log.info("link %s: %s", self.spec.url, state.value)
            for cb in self._listeners:
                cb(state)

    def _housekeeping(self) -> None:
        now = self._wall()
        if now - self._last_housekeeping < 1.0:
            return
        self._last_housekeeping = now
        self.send(
            M.MAVLink_heartbeat_message(
                M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3
            )
        )
        lockstep = self.clock is not None and self.clock.lockstep
        if self.target is not None and not lockstep:
            self.send(M.MAVLink_timesync_message(0, round(now * 1e9)))
        if (
            self.state == LinkState.CONNECTED
            and not lockstep
            and now - self._last_heartbeat > HEARTBEAT_TIMEOUT
        ):
            self._set_state(LinkState.LOST)

    def _stamp(self, msg: Message) -> float:
        clock = self.clock
        return clock.stamp(msg) if clock is not None else self._wall()

    def _handle(self, msg: Message) -> None:
        stamp = self._stamp(msg)
        if self.tlog is not None:
            clock = self.clock
            self.tlog.write(
                msg.get_msgbuf(), RECEIVED, clock.unix(stamp) if clock is not None else None
            )
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        target = self.target or self._discover(msg, src)
        if target is None or src[0] != target[0]:
            return
        self._count(src, msg.get_seq())
        kind = msg.get_type()
        if kind == "HEARTBEAT" and src == target:
            self._last_heartbeat = self._wall()
            if self.state != LinkState.CONNECTED:
                self._set_state(LinkState.CONNECTED)
            self._connected.set()
        if kind == "TIMESYNC" and msg.tc1 != 0 and msg.ts1 != 0:
            self.rtt_ms = (self._wall() * 1e9 - msg.ts1) * 1e-6
        # the vehicle's state is its autopilot's: a camera's or a companion computer's
        # heartbeat (another component of the same system) says nothing of mode or arming
        item = None if kind == "HEARTBEAT" and src != target else self.telemetry.update(msg, stamp)
        if isinstance(item, StatusText):
            with self._texts:
                self._texts.notify_all()
        self._answer_waiters(msg)
        if item is not None or kind == "COMMAND_ACK":
            for cb in self._listeners:
                cb(item if item is not None else msg)

    def _discover(self, msg: Message, src: tuple[int, int]) -> tuple[int, int] | None:
        """The vehicle, if `msg` is the first heartbeat of one (not a ground station; the
        system asked for, if one was)."""
        if (
            msg.get_type() == "HEARTBEAT"
            and msg.type != M.MAV_TYPE_GCS
            and msg.autopilot != M.MAV_AUTOPILOT_INVALID
            and self._want_target in (None, src[0])
        ):
            self.target = src
            self.telemetry.sysid = src[0]
        return self.target

    def _answer_waiters(self, msg: Message) -> None:
        with self._waiters_lock:
            for w in list(self._waiters):
                if w.match(msg):
                    w.msg = msg
                    w.event.set()
                    self._waiters.remove(w)

    def _count(self, src: tuple[int, int], seq: int) -> None:
        last = self._seq.get(src)
        self._seq[src] = seq
        self.received += 1
        self._window.append(1)
        if last is not None:
            gap = (seq - last - 1) % 256
            if 0 < gap < 128:  # a big jump is a restart, not 200 lost packets
                self.lost += gap
                self._window.extend([0] * min(gap, 50))

    # -- waiting for answers ------------------------------------------------------------

    def expect(self, match: Callable[[Message], bool]) -> _Waiter:
        """Register interest in a message before sending what provokes it."""
        w = _Waiter(match)
        with self._waiters_lock:
            self._waiters.append(w)
        return w

    def wait(self, waiter: _Waiter, timeout: float) -> Message | None:
        """The awaited message, or None after `timeout` s of wall time."""
        if not waiter.event.wait(timeout):
            with self._waiters_lock:
                if waiter in self._waiters:
                    self._waiters.remove(waiter)
                    return None
            # else the reader answered it as the wait ended (it sets, then removes, locked)
        return waiter.msg

    def exchange(
        self, msg: Message, answer: Callable[[Message], bool], timeout: float, tries: int
    ) -> tuple[Message | None, int]:
        """Send `msg` until a message that `answer` accepts comes, at most `tries` times,
        waiting `timeout` s of wall time after each: (the answer, or None; the sends after
        the first)."""
        for attempt in range(tries):
            waiter = self.expect(answer)
            self.send(msg)
            reply = self.wait(waiter, timeout)
            if reply is not None:
                return reply, attempt
        return None, tries - 1

    def vehicle_id(self) -> tuple[int, int]:
        """(system, component) of the vehicle; LinkLost before one has been heard."""
        if self.target is None:
            raise LinkLost("no vehicle yet")
        return self.target

    def reason_since(self, since: float) -> str:
        """The vehicle's STATUSTEXT explaining a refusal (waits briefly for it)."""

        def reasons() -> list[StatusText]:
            return [
                t
                for t in list(self.telemetry.texts)
                if t.time >= since and t.severity <= Severity.WARNING
            ]

        with self._texts:
            found = self._texts.wait_for(reasons, REASON_WAIT)
        return found[-1].text if found else ""

    # -- commands -----------------------------------------------------------------------

    def command(
        self,
        command: int,
        *params: float,
        what: str | None = None,
        use_int: bool = False,
        x: int = 0,
        y: int = 0,
        z: float = math.nan,
        frame: int = M.MAV_FRAME_GLOBAL,
        timeout: float = COMMAND_TIMEOUT,
        retries: int = COMMAND_RETRIES,
        stop: Callable[[], str] | None = None,
    ) -> Message:
        """Send a command until acknowledged; returns the ACK, raises CommandError. `stop`
        says why not to send it (again), or "" to go on."""
        sysid, compid = self.vehicle_id()
        what = what or f"command {command}"
        p = [float(v) for v in params] + [math.nan] * (7 - len(params))
        since = self.now()
        working = threading.Event()

        def final(m: Message) -> bool:
            """The command's final ACK; an IN_PROGRESS one only says the vehicle is at it
            (one waiter for both: the final ACK may be right behind it)."""
            if m.get_type() != "COMMAND_ACK" or m.command != command:
                return False
            if m.result == M.MAV_RESULT_IN_PROGRESS:
                working.set()
                return False
            return True

        for attempt in range(retries + 1):
            if stop is not None and (why := stop()):
                raise CommandError(what, None, why)
            working.clear()
            waiter = self.expect(final)
            if use_int:
                msg = M.MAVLink_command_int_message(
                    sysid, compid, frame, command, 0, 0, *p[:4], x, y, z
                )
            else:
                msg = M.MAVLink_command_long_message(sysid, compid, command, attempt, *p)
            self.send(msg)
            patience = timeout
            while not waiter.event.wait(patience) and working.is_set():
                working.clear()  # each IN_PROGRESS gives the vehicle longer
                patience = 3 * timeout
            ack = self.wait(waiter, 0.0)
            if ack is None:
                log.info("%s: no ACK (attempt %d)", what, attempt + 1)
                continue
            if ack.result != M.MAV_RESULT_ACCEPTED:
                raise CommandError(what, ack.result, self.reason_since(since))
            return ack
        raise CommandError(what, None)

    def wall(self) -> float:
        """The link's wall clock (monotonic seconds)."""
        return self._wall()

    def now(self) -> float:
        """The flight clock's time (the wall clock's before the session set one)."""
        clock = self.clock
        return clock.now() if clock is not None else self._wall()

    def arm(
        self, force: bool = False, kills: int | None = None, stop: Callable[[], str] | None = None
    ) -> None:
        """Arm (force: without the vehicle's checks); the position the vehicle reports as it
        accepts is this flight's home (`telemetry.armed_at_enu`). A kill sent since `kills`
        (the count when the caller's action began; default: now) makes it fail, before the
        ARM or after (its ACK may have been the kill's); so does `stop` saying why."""
        since = self.kills if kills is None else kills

        def refused() -> str:  # never arm after a kill, and never on the kill's ACK
            if self.kills != since:
                return "a kill was sent meanwhile"
            return stop() if stop is not None else ""

        force_p = FORCE_MAGIC if force else math.nan
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, force_p, what="arm", stop=refused)
        if why := refused():
            raise CommandError("arm", None, why)
        self.telemetry.mark_armed()

    def disarm(self) -> None:
        """Disarm (refused in the air)."""
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, what="disarm")

    def kill(self) -> None:
        """Stop the motors now, in the air too: sent three times without waiting (and
        `confirm_kill` sends it again until the vehicle says it is disarmed)."""
        self.kills += 1
        sysid, compid = self.target or (self._want_target or 1, 1)
        for _ in range(3):
            self.send(
                M.MAVLink_command_long_message(
                    sysid, compid, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, FORCE_MAGIC, 0, 0, 0, 0, 0
                )
            )

    def confirm_kill(self, timeout: float = KILL_CONFIRM) -> bool:
        """After `kill`: send it again every `KILL_REPEAT` s until the vehicle's heartbeat
        says disarmed; whether it did within `timeout` s of wall time."""
        end = self._wall() + timeout
        while self.telemetry.armed:
            if self._wall() >= end:
                return False
            if self._stop.wait(KILL_REPEAT):
                return not self.telemetry.armed
            if self.telemetry.armed:
                self.kill()
        return True

    def takeoff(self, altitude_amsl: float = math.nan) -> None:
        """AUTO.TAKEOFF to an altitude (NaN: the vehicle's MIS_TAKEOFF_ALT)."""
        self.command(M.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 6), altitude_amsl, what="take-off")

    def land(self) -> None:
        """AUTO.LAND where the vehicle is."""
        self.command(M.MAV_CMD_NAV_LAND, what="land")

    def return_to_launch(self) -> None:
        """AUTO.RTL."""
        self.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="return")

    def set_mode(self, mode: Px4Mode) -> None:
        """A PX4 flight mode (DO_SET_MODE, as MAVSDK sends it)."""
        main, sub = mode.value
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            M.MAV_MODE_FLAG_SAFETY_ARMED if self.telemetry.armed else 0
        )
        self.command(M.MAV_CMD_DO_SET_MODE, base, main, sub, what=f"mode {mode.label}")

    def set_rate(self, msg_id: int, hz: float) -> None:
        """Ask for a message at `hz` (0: its default rate, negative: off)."""
        interval = 0 if hz == 0 else -1 if hz < 0 else 1e6 / hz
        self.command(
            M.MAV_CMD_SET_MESSAGE_INTERVAL,
            msg_id,
            interval,
            what=f"rate of message {msg_id}",
            retries=REQUEST_RETRIES,
        )

    def request(self, msg_id: int) -> None:
        """Ask for one message now (REQUEST_MESSAGE)."""
        self.command(
            M.MAV_CMD_REQUEST_MESSAGE, msg_id, what=f"message {msg_id}", retries=REQUEST_RETRIES
        )
