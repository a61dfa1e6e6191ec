"""The fakes the link's tests drive: a PX4-looking vehicle whose behaviour a test scripts
(`FakeVehicle`, raw pymavlink on a UDP port) and the link's wall clock (`FakeWall`).

What the link does on time (its heartbeat, TIMESYNC, declaring the link lost) happens when
the test moves the clock, and moving it returns once the link has looked at the new time.
That something did not happen is read after a mark sent behind it has arrived: one socket to
another on loopback keeps the order (`FakeVehicle.hears_all_from`, `FakeVehicle.heard_by`).
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterator

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.px4 import Px4Mode
from groundstation.link.vehicle_link import VehicleLink

__all__ = ["JUST", "PATIENCE", "FakeVehicle", "FakeWall", "eventually", "fake_link"]

M = mavlink
PATIENCE = 5.0
"""[s of real time] The longest a message may take on loopback before a test fails."""
JUST = 1e-6
"""[s of wall time] Just short of a moment the link acts at."""


class FakeWall:
    """Monotonic seconds that move only when the test says. Once `drive` has given it the
    link, moving it returns only when the link's housekeeping (its heartbeat, TIMESYNC and
    loss check, the link's work on the wall clock) has run at the new time."""

    def __init__(self) -> None:
        self.t = 1000.0
        self._driven = False
        self._passes = 0
        self._passed = threading.Condition()

    def __call__(self) -> float:
        return self.t

    def drive(self, link: VehicleLink) -> None:
        """Count `link`'s housekeeping passes, so that moving the clock can wait for one."""
        housekeeping = link._housekeeping

        def counted() -> None:
            housekeeping()
            with self._passed:
                self._passes += 1
                self._passed.notify_all()

        link._housekeeping = counted
        self._driven = True

    def to(self, t: float) -> None:
        """Move to `t`."""
        self.t = t
        if not self._driven:
            return
        with self._passed:
            # the pass under way may have read the clock before it moved: the one after it
            # is the first sure to see the new time, and done once counted
            target = self._passes + 2
            if not self._passed.wait_for(lambda: self._passes >= target, PATIENCE):
                raise AssertionError(f"the link's housekeeping did not run within {PATIENCE} s")

    def advance(self, seconds: float) -> None:
        """Move `seconds` on."""
        self.to(self.t + seconds)


def eventually(condition, what: str, patience: float = PATIENCE) -> None:
    """Wait (real time) for something the link or the vehicle does on a message."""
    end = time.monotonic() + patience
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {patience:g} s")
        time.sleep(0.005)


class FakeVehicle:
    """A PX4-looking vehicle on a UDP port whose behaviour the test scripts. What it sends
    other than its heartbeat and answers goes out from its own thread (`soon`), in order
    with them."""

    def __init__(self):
        self.conn = mavutil.mavlink_connection(
            "udpin:127.0.0.1:0", source_system=1, source_component=1
        )
        self.url = f"udpout:127.0.0.1:{self.conn.port.getsockname()[1]}"
        self.beating = True
        self.beat_period = 0.1
        self.armed = False  # as the heartbeat says; ARM_DISARM commands answered change it
        self.drop_commands = 0  # ignore this many COMMAND_LONGs before answering
        self.answer = M.MAV_RESULT_ACCEPTED
        self.in_progress_first = False  # an IN_PROGRESS ACK just before the final one
        self.final_after = 0.0  # [s] between the IN_PROGRESS and the final ACK
        self.seq_jumps = 0  # skip this many sequence numbers once
        self.answer_timesync = threading.Event()  # reply to a TIMESYNC only when set
        self.answer_timesync.set()
        self.silent = False  # no answer to anything (its heartbeat is `beating`'s)
        self.gcs_heartbeats = []
        self.timesyncs = []
        self.commands = []
        self.marks: list[int] = []  # the marks heard from the link
        self._marks = 0
        self._soon: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.beating and now >= next_beat and self.conn.mav is not None:
                next_beat = now + self.beat_period
                self._beat()
            while not self._soon.empty():
                self._soon.get()()
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is not None:
                self._take(m)

    def _beat(self):
        if self.seq_jumps:
            self.conn.mav.seq = (self.conn.mav.seq + self.seq_jumps) % 256
            self.seq_jumps = 0
        self.conn.mav.heartbeat_send(
            M.MAV_TYPE_QUADROTOR,
            M.MAV_AUTOPILOT_PX4,
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | (M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0),
            Px4Mode.POSCTL.custom_mode,
            M.MAV_STATE_STANDBY,
        )

    def _take(self, m):
        kind = m.get_type()
        if self.silent and kind != "NAMED_VALUE_INT":  # it still notes the link's marks
            return
        if kind == "HEARTBEAT":
            self.gcs_heartbeats.append(m)
        elif kind == "NAMED_VALUE_INT" and m.name == "mark":
            self.marks.append(m.value)
        elif kind == "COMMAND_LONG":
            self.commands.append(m)
            if self.drop_commands > 0:
                self.drop_commands -= 1
                return
            if m.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = m.param1 == 1
            if self.answer != M.MAV_RESULT_ACCEPTED:
                self.conn.mav.statustext_send(M.MAV_SEVERITY_CRITICAL, b"Arming denied: testing")
            src = (m.get_srcSystem(), m.get_srcComponent())
            if self.in_progress_first:
                self.conn.mav.command_ack_send(m.command, M.MAV_RESULT_IN_PROGRESS, 50, 0, *src)
                time.sleep(self.final_after)  # the vehicle at work: scripted, not a wait
            self.conn.mav.command_ack_send(m.command, self.answer, 0, 0, *src)
        elif kind == "TIMESYNC" and m.tc1 == 0:
            self.timesyncs.append(m)
            self.answer_timesync.wait(PATIENCE)
            self.conn.mav.timesync_send(123, m.ts1)

    def soon(self, send: Callable[[], None]) -> None:
        """Have the vehicle's thread call `send` next, after its heartbeat if one is due."""
        self._soon.put(send)

    def _mark(self) -> int:
        self._marks += 1
        return self._marks

    def hears_all_from(self, link: VehicleLink) -> None:
        """Wait until this vehicle has taken in all that `link` has sent so far."""
        mark = self._mark()
        link.send(M.MAVLink_named_value_int_message(0, b"mark", mark))
        eventually(lambda: mark in self.marks, "the link's mark")

    def heard_by(self, link: VehicleLink) -> None:
        """Wait until `link` has handled all that this vehicle has sent so far (and all that
        `soon` has queued)."""
        mark = self._mark()
        waiter = link.expect(
            lambda m: m.get_type() == "NAMED_VALUE_INT" and m.name == "mark" and m.value == mark
        )
        self.soon(lambda: self.conn.mav.named_value_int_send(0, b"mark", mark))
        assert link.wait(waiter, PATIENCE) is not None, f"the vehicle's mark: not in {PATIENCE} s"

    def close(self):
        self._stop.set()
        self.answer_timesync.set()
        self._thread.join(1.0)
        self.conn.close()


@contextlib.contextmanager
def fake_link() -> Iterator[tuple[FakeVehicle, VehicleLink, FakeWall]]:
    """A link on a `FakeWall` to a `FakeVehicle`, connected."""
    v = FakeVehicle()
    wall = FakeWall()
    link = VehicleLink(v.url, wall=wall)
    wall.drive(link)
    try:
        link.wait_connected(PATIENCE)
        yield v, link, wall
    finally:
        link.close()
        v.close()
