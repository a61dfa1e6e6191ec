"""The link's connection to one vehicle and the thread that reads it: `LinkReader` opens the
connection, sends (thread-safe, to the tlog too), and runs a reader thread that parses
everything the vehicle sends, finds the vehicle, keeps `telemetry` up to date, answers the
threads waiting for a message (`groundstation.link.waiters`) and calls the listeners.

Once a second of wall time the reader's housekeeping sends the ground station's HEARTBEAT
and a TIMESYNC (round-trip latency) and declares the link lost after `SILENCE_TIMEOUT` s
in which nothing came from the vehicle's autopilot (`groundstation.link.health`). A serial
or TCP connection that fails is reopened, with back-off. The commands are
`groundstation.link.vehicle_link`'s.

Time: `clock` (a `groundstation.flight.clock` clock, wired in by the session) stamps what
arrives; in lockstep it is the vehicle's time, so the same flight gives the same log. `wall`
(monotonic seconds, injectable so that tests drive it) paces the heartbeat and TIMESYNC and
times the link's loss; waiting for an answer is a timeout on an event, never a sleep.
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from common.mavlink import fastpath
from common.mavlink.dialect import Message, Severity, mavlink
from common.mavlink.impair import Impairment
from common.mavlink.links import Link, LinkError, parse_link
from common.mavlink.signing import stamp_now
from common.mavlink.tlog import RECEIVED, SENT, TlogWriter
from common.waker import Waker
from groundstation.link.health import (
    SILENCE_TIMEOUT,
    LinkLost,
    LinkState,
    LinkStatus,
    PacketCount,
)
from groundstation.link.telemetry import StatusText, VehicleTelemetry
from groundstation.link.waiters import Waiter, Waiters

if TYPE_CHECKING:
    from groundstation.flight.clock import Clock

__all__ = ["LinkReader"]

log = logging.getLogger("hummingbird.link")
M = mavlink

REASON_WAIT = 0.3
"""After a refusal, how long to wait for the STATUSTEXT that says why [s of wall time]."""
HOUSEKEEPING_PERIOD = 1.0
"""[s of wall time] How often the ground station's heartbeat and TIMESYNC go out and the
vehicle's heartbeat is checked."""
SELECT_TIMEOUT = 0.05
"""[s] The longest the reader waits for a message before its housekeeping looks at the
wall clock."""
REOPEN_FIRST = 0.5
REOPEN_MAX = 8.0
"""[s] Delays before reopening a failed serial or TCP connection: the first, doubling up to
the longest, and back to the first once one opens."""


class LinkReader:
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
        self._waiters = Waiters()
        self._listeners: tuple[Callable[[object], None], ...] = ()
        self._texts = threading.Condition()  # notified on every STATUSTEXT
        self._stop = threading.Event()
        self._waker = Waker()  # close() ends the reader's wait at once
        self._connected = threading.Event()
        self._last_heard = -math.inf  # wall time of the last message from the autopilot
        self._last_housekeeping = -math.inf
        self._packets = PacketCount()
        self.rtt_ms = math.nan
        self.faults = 0
        """Messages whose handling raised (a bug: logged with its traceback, the reader goes
        on; before, a ValueError made a serial or TCP link reopen, anything else ended the
        reader)."""
        self._reopen_delay = REOPEN_FIRST
        self._thread = threading.Thread(target=self._run, name="mavlink link", daemon=True)
        self._thread.start()

    @property
    def received(self) -> int:
        """Packets received from the vehicle."""
        return self._packets.received

    @property
    def lost(self) -> int:
        """Packets of the vehicle's lost on the way (gaps in their sequence numbers)."""
        return self._packets.lost

    # -- life cycle ---------------------------------------------------------------------

    def close(self) -> None:
        """Stop the reader and close the connection (the tlog is the owner's)."""
        self._waker.wake()
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)
        self._link.close()
        self._waker.close()

    def wait_connected(self, timeout: float) -> tuple[int, int]:
        """Wait (wall time) for the vehicle's first heartbeat; returns (sysid, compid)."""
        if not self._connected.wait(timeout):
            raise LinkLost(f"no vehicle heartbeat on {self.spec.url} within {timeout:g} s")
        return self.vehicle_id()

    def status(self) -> LinkStatus:
        """Link quality now."""
        return LinkStatus(
            self.state,
            self.target,
            self.received,
            self.lost,
            self._packets.loss(),
            self.rtt_ms,
            self._wall() - self._last_heard,
            self.spec.url,
        )

    def add_listener(self, callback: Callable[[object], None]) -> None:
        """Call `callback(item)` on the reader thread for every new Position, StatusText or
        COMMAND_ACK, and every change of `state` (keep it short: it holds up the reader)."""
        self._listeners = (*self._listeners, callback)

    def remove_listener(self, callback: Callable[[object], None]) -> None:
        """Stop calling `callback`."""
        self._listeners = tuple(cb for cb in self._listeners if cb != callback)

    def vehicle_id(self) -> tuple[int, int]:
        """(system, component) of the vehicle; LinkLost before one has been heard."""
        if self.target is None:
            raise LinkLost("no vehicle yet")
        return self.target

    def wall(self) -> float:
        """The link's wall clock (monotonic seconds)."""
        return self._wall()

    def now(self) -> float:
        """The flight clock's time (the wall clock's until the session sets one)."""
        clock = self.clock
        return clock.now() if clock is not None else self._wall()

    # -- sending ------------------------------------------------------------------------

    def send(self, msg: Message, flush: bool = True) -> None:
        """Send one message (thread-safe); logged. With `flush` False it waits for the next
        send, so that several go in one datagram (the setpoints of a lockstep grant: the
        vehicle wakes once for them all); on an impaired link each goes alone (a radio loses
        messages one by one)."""
        with self._send_lock:
            stamp_now(self._link.conn.mav)
            self._link.conn.mav.seq = self._link.next_seq()  # `pack` alone does not count
            packet = fastpath.pack(msg, self._link.conn.mav)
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

    # -- waiting for answers ------------------------------------------------------------

    def expect(self, match: Callable[[Message], bool]) -> Waiter:
        """Register interest in a message before sending what provokes it."""
        return self._waiters.expect(match)

    def wait(self, waiter: Waiter, timeout: float) -> Message | None:
        """The awaited message, or None after `timeout` s of wall time."""
        return self._waiters.wait(waiter, timeout)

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

    # -- the reader thread --------------------------------------------------------------

    def _run(self) -> None:
        if self.spec.kind != "udpin":
            # our first heartbeat now, not after a select's wait: the vehicle hears of us,
            # and answers, at once (a udpin link has no peer to send to before one is heard)
            self._housekeeping()
        while not self._stop.is_set():
            try:
                link = self._link.fileno()
                waker = self._waker.fileno()
                ready, _, _ = select.select([link, waker], [], [], SELECT_TIMEOUT)
                if link in ready:
                    for msg in self._link.read():
                        self._take(msg)
            except (OSError, ValueError) as exc:
                self._reopen(exc)
            self._housekeeping()

    def _reopen(self, exc: Exception) -> None:
        if self.spec.kind.startswith("udp"):
            return
        log.warning("link %s: %s; reopening in %.1f s", self.spec.url, exc, self._reopen_delay)
        self._set_state(LinkState.LOST)
        self._stop.wait(self._reopen_delay)
        self._reopen_delay = min(self._reopen_delay * 2, REOPEN_MAX)
        with contextlib.suppress(Exception):
            self._link.close()
        try:
            self._link = Link(
                self.spec, self.sysid, self.compid, self._signing_key, self._impairment
            )
            self._reopen_delay = REOPEN_FIRST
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
        if now - self._last_housekeeping < HOUSEKEEPING_PERIOD:
            return
        self._last_housekeeping = now
        self.send(
            M.MAVLink_heartbeat_message(
                M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3
            )
        )
        # a lockstep vehicle stands still between grants: its heartbeats keep no wall-clock
        # pace and a round trip means nothing; one that stops answering is the lockstep
        # clock's to notice (a grant unanswered)
        lockstep = self.clock is not None and self.clock.lockstep
        if self.target is not None and not lockstep:
            self.send(M.MAVLink_timesync_message(0, round(now * 1e9)))
        if (
            self.state == LinkState.CONNECTED
            and not lockstep
            and now - self._last_heard > SILENCE_TIMEOUT
        ):
            self._set_state(LinkState.LOST)

    def _take(self, msg: Message) -> None:
        """Handle one message; one that no handler foresaw is counted and logged, and the
        reader reads on (the endpoint does the same on the vehicle's side)."""
        try:
            self._handle(msg)
        except Exception:
            self.faults += 1
            log.exception("%s from the vehicle: not handled", msg.get_type())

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
        self._packets.count(src, msg.get_seq())
        kind = msg.get_type()
        if src == target and kind != "RADIO_STATUS":
            self._last_heard = self._wall()
        if kind == "HEARTBEAT" and src == target:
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
        self._waiters.answer(msg)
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
