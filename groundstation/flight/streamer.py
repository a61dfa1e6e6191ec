"""The setpoint streamer: SET_POSITION_TARGET_LOCAL_NED at 50 Hz (1-200 Hz) from a
trajectory, on absolute deadlines.

Each setpoint is the trajectory sampled at its own deadline t0 + k / rate, carrying
position, velocity and acceleration feed-forward and yaw (world ENU inside, converted to
NED here). Deadlines never drift: a late tick is recorded, and if a whole period was missed
the missed ticks are skipped (counted), never sent in a bunch.

In real time the streamer is a thread of its own (`start()`), at a real-time priority where
the system allows, independent of whatever writes a log (the terminal UI draws in another
process: `groundstation.console.host`). In lockstep, the owner calls `advance(t)`: the setpoints
due up to t are sent stamped with their deadlines (the vehicle applies each at its time)
and then the vehicle is granted time up to t. The source can be swapped at any moment
(`set_source`); with none, nothing is sent (the vehicle's own failsafe takes over).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from common.frames import enu_to_ned_floats, yaw_enu_to_ned
from common.mavlink.dialect import IGNORE_YAW_RATE, VECTOR_BITS, Message, mavlink
from groundstation.flight.clock import Clock
from groundstation.link.vehicle_link import VehicleLink
from groundstation.trajectories.base import Setpoint

__all__ = ["SetpointStreamer", "StreamStats", "setpoint_message"]

log = logging.getLogger("hummingbird.streamer")

MASK_POS_VEL_ACC_YAW = IGNORE_YAW_RATE
"""type_mask: position, velocity, acceleration and yaw used; yaw rate ignored."""
LATE = 1e-3
"""A tick more than this late [s] counts as late."""
REALTIME_PRIORITY = 20
"""SCHED_FIFO priority of the streamer thread: above normal threads, below the kernel's
interrupt threads (50)."""

Source = Callable[[float], Setpoint]
"""The setpoint at ground-station time t."""


def setpoint_message(sp: Setpoint, time_ms: int, target: tuple[int, int]) -> Message:
    """SET_POSITION_TARGET_LOCAL_NED for a world-ENU setpoint; a NaN component is sent as
    ignored (its type_mask bit set), so a setpoint can leave an axis to the vehicle."""
    mask = MASK_POS_VEL_ACC_YAW
    fields: list[float] = []
    # plain floats: numpy on 3-vectors cost more than the rest of the message (50 Hz)
    for v, bits in zip((sp.pos, sp.vel, sp.acc), VECTOR_BITS, strict=True):
        for i, x in enumerate(enu_to_ned_floats(v)):
            if math.isfinite(x):
                fields.append(x)
            else:
                mask |= bits[i]
                fields.append(0.0)
    return mavlink.MAVLink_set_position_target_local_ned_message(
        time_ms & 0xFFFFFFFF,
        target[0],
        target[1],
        mavlink.MAV_FRAME_LOCAL_NED,
        mask,
        *fields,
        yaw_enu_to_ned(sp.yaw),
        0.0,
    )


@dataclass(frozen=True)
class StreamStats:
    """How the stream kept time."""

    sent: int
    late: int  # ticks more than LATE behind their deadline
    skipped: int  # ticks dropped after missing a whole period
    lateness_p50: float  # [s], over the recent window
    lateness_p99: float
    lateness_max: float
    drift: float  # [s]: last send time - its deadline (0 = on schedule)


def _check_rate(rate: float) -> None:
    if not 1.0 <= rate <= 200.0:
        raise ValueError(f"setpoint rate {rate:g} Hz is outside 1-200 Hz")


def _realtime_priority() -> bool:
    """Raise the calling thread to SCHED_FIFO (a busy machine then still wakes it within
    microseconds: bench/streamer_jitter.py); without the privilege (CAP_SYS_NICE or an
    rtprio limit) it stays a normal thread, said once in the log."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except (AttributeError, OSError) as exc:
        log.info("setpoint streamer at normal priority (no real-time priority: %s)", exc)
        return False
    log.info("setpoint streamer at real-time priority SCHED_FIFO %d", REALTIME_PRIORITY)
    return True


class SetpointStreamer:
    """Streams a source's setpoints to the vehicle at `rate` Hz."""

    def __init__(self, link: VehicleLink, clock: Clock, rate: float = 50.0) -> None:
        _check_rate(rate)
        self.link = link
        self.clock = clock
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self._source: Source | None = None
        self._lock = threading.Lock()
        self._t0: float | None = None
        self._k = 0
        self.sent = 0
        self.late = 0
        self.skipped = 0
        self._lateness: deque = deque(maxlen=3000)
        self._last_lateness = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.last_setpoint: Setpoint | None = None
        self.realtime = False
        """The thread runs at a real-time priority (SCHED_FIFO), where the system allows."""

    # -- what to send -------------------------------------------------------------------

    def set_source(self, source: Source | None) -> None:
        """Stream `source` from the next tick on (None: stop sending)."""
        with self._lock:
            self._source = source

    def set_rate(self, rate: float) -> None:
        """Stream at `rate` Hz from the next tick on (the ticks keep their phase there)."""
        _check_rate(rate)
        if rate == self.rate:
            return
        with self._lock:
            if self._t0 is not None:
                self._t0, self._k = self.deadline(self._k), 0
            self.rate = float(rate)
            self.period = 1.0 / self.rate

    def reset_stats(self) -> None:
        """Count from now (a new flight's figures)."""
        self.sent = self.late = self.skipped = 0
        self._lateness.clear()
        self._last_lateness = 0.0

    @property
    def streaming(self) -> bool:
        """A source is set."""
        return self._source is not None

    def deadline(self, k: int) -> float:
        """Tick k's deadline (the first tick's is set when streaming begins)."""
        assert self._t0 is not None, "the stream has not begun"
        return self._t0 + k * self.period

    def _send(self, t: float, flush: bool = True) -> None:
        with self._lock:
            source = self._source
        if source is None or self.link.target is None:
            return
        sp = source(t)
        self.link.send(setpoint_message(sp, round(t * 1000), self.link.target), flush)
        self.last_setpoint = sp
        self.sent += 1

    def _record(self, lateness: float) -> None:
        self._lateness.append(lateness)
        self._last_lateness = lateness
        if lateness > LATE:
            self.late += 1

    # -- lockstep -----------------------------------------------------------------------

    def advance(self, t: float) -> None:
        """Send every setpoint due up to `t` (stamped), then let the vehicle run to `t`."""
        if self._t0 is None:
            self._t0 = self.clock.now()
        try:
            while self.deadline(self._k) <= t + 1e-9:
                self._send(self.deadline(self._k), flush=False)  # they go with the grant
                self._record(0.0)
                self._k += 1
            self.clock.sleep_until(t)
        finally:
            self.link.flush()  # without a grant (or after a failure) they go on their own

    # -- real time ----------------------------------------------------------------------

    def start(self) -> None:
        """Stream in a thread of its own on the wall clock."""
        if self._thread is not None:
            return
        # a setpoint must not wait for the GIL longer than its deadline allows
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        self.begin()
        self._thread = threading.Thread(target=self._run, name="setpoint streamer", daemon=True)
        self._thread.start()

    def begin(self) -> None:
        """Take now as the first deadline."""
        self._t0 = self.clock.now()
        self._k = 0

    def _run(self) -> None:
        self.realtime = _realtime_priority()
        while not self._stop.is_set():
            self.step()

    def step(self) -> None:
        """One real-time tick: wait for the next deadline and send its setpoint; after a
        whole period missed, skip the missed ticks (counted), never send them in a bunch."""
        due = self.deadline(self._k)
        lateness = self.clock.sleep_until(due)
        if self._stop.is_set():
            return
        if lateness > self.period:
            missed = int(lateness // self.period)
            self.skipped += missed
            self._k += missed
            due = self.deadline(self._k)
            lateness = max(0.0, self.clock.now() - due)
        self._send(due)
        self._record(lateness)
        self._k += 1

    def stop(self) -> None:
        """Stop the thread (real time)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(1.0)

    def lateness(self, last: int | None = None) -> np.ndarray:
        """The last `last` ticks' lateness [s] (all kept: 3000), oldest first."""
        lat = np.array(self._lateness)
        return lat if last is None else lat[max(0, len(lat) - last) :]

    def stats(self) -> StreamStats:
        """Timing so far."""
        lat = np.array(self._lateness) if self._lateness else np.zeros(1)
        return StreamStats(
            self.sent,
            self.late,
            self.skipped,
            float(np.percentile(lat, 50)),
            float(np.percentile(lat, 99)),
            float(lat.max()),
            self._last_lateness,
        )
