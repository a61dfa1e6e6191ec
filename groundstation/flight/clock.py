"""The ground station's clocks: the wall clock, or the simulated vehicle's in lockstep.

Both give `now()` in seconds, `sleep_until(t)` on absolute deadlines, `stamp(msg)` (the
time of a received message) and `unix(t)` (for log records). `WallClock` is monotonic time
since it was made. `LockstepClock` is the vehicle's own time: `sleep_until(t)` grants the
vehicle time up to t (MAV_CMD_USER_1, docs/px4-compat.md) and returns once it has got there,
with everything it sent on the way already received; a message is stamped with its
`time_boot_ms`. So in fast mode a 140 s mission takes seconds, and a seed gives the same
flight and the same log every time.
"""

from __future__ import annotations

import math
import time
from typing import Protocol

from common.mavlink.dialect import Message, mavlink
from common.mavlink.px4 import LOCKSTEP_COMMAND
from groundstation.link.vehicle_link import LinkLost, VehicleLink

__all__ = ["Clock", "LockstepClock", "WallClock", "session_clock"]

GRANT_TIMEOUT = 30.0
"""Wall seconds a lockstep grant may take before the vehicle counts as lost."""
GRANT_RESEND = 0.05
"""[s of wall time] The longest wait for a grant's ACK before it is sent again. The wait is
four times the usual round trip of a grant (smoothed as TCP smooths its round trip), at
least `GRANT_RESEND_MIN`, doubled at each try: once the round trip is learnt, a lost grant
costs about 10 ms, not 50. Asking again for a time already reached costs one more ACK,
nothing else."""
GRANT_RESEND_MIN = 0.01


class Clock(Protocol):
    """A session's flight clock (seconds)."""

    lockstep: bool
    """Time advances only as the vehicle is granted it."""

    def now(self) -> float:
        """The flight time now [s]."""

    def sleep_until(self, t: float) -> float:
        """Wait until flight time `t`; how late it woke [s]."""

    def stamp(self, msg: Message) -> float:
        """The flight time of a message received now."""

    def unix(self, t: float) -> float:
        """The Unix time of flight time `t` (for log records)."""


def session_clock(link: VehicleLink, speed: float) -> Clock:
    """The clock of a session on `link` at `speed` (infinite: lockstep with the vehicle),
    wired into the link, which stamps what it receives with it."""
    clock: WallClock | LockstepClock = (
        LockstepClock(link) if math.isinf(speed) else WallClock(speed)
    )
    link.clock = clock
    if isinstance(clock, LockstepClock):
        clock.sync()
    return clock


class WallClock:
    """Monotonic wall time [s] since this clock was made, times `speed` (a vehicle running
    at N times real time, `groundstation sim --speed N`, is flown on a clock N times fast)."""

    lockstep = False

    def __init__(self, speed: float = 1.0) -> None:
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError("a wall clock's speed must be positive and finite")
        self.speed = speed
        self._t0 = time.monotonic()
        self._unix0 = time.time()

    def now(self) -> float:
        """Seconds since the clock started."""
        return (time.monotonic() - self._t0) * self.speed

    def sleep_until(self, t: float) -> float:
        """Sleep until `t`; returns how late it woke [s] (the scheduler's wake-up latency,
        or how late the call already was)."""
        remaining = t - self.now()
        if remaining > 0:
            time.sleep(remaining / self.speed)
        return max(0.0, self.now() - t)

    def stamp(self, msg: Message) -> float:
        """Received messages are stamped on arrival."""
        return self.now()

    def unix(self, t: float) -> float:
        """Unix time of clock time t."""
        return self._unix0 + t


class LockstepClock:
    """The lockstep vehicle's time, advanced by grants over `link`."""

    lockstep = True

    def __init__(self, link: VehicleLink) -> None:
        self.link = link
        self._unix0 = time.time()
        self._t = 0.0
        self._round_trip = GRANT_RESEND / 4  # smoothed, of grants answered at the first try

    def sync(self) -> None:
        """Take the vehicle's time as the clock's (a grant of nothing: where it stands)."""
        self._t = self._grant(0) / 1000.0

    def now(self) -> float:
        """The vehicle time reached by the last grant [s]."""
        return self._t

    def _grant(self, target_ms: int) -> int:
        sysid, compid = self.link.target or (1, 1)
        grant = mavlink.MAVLink_command_int_message(
            sysid, compid, 0, LOCKSTEP_COMMAND, 0, 0, 0, 0, 0, 0, target_ms, 0, 0
        )
        ack = None
        # a grant or its ACK lost on a bad link: ask again (a grant of a time already
        # reached is acknowledged at once, so asking twice costs nothing)
        wall = self.link.wall
        start = wall()
        resend = min(GRANT_RESEND, max(GRANT_RESEND_MIN, 4 * self._round_trip))
        tries = 0
        while ack is None and wall() - start < GRANT_TIMEOUT:
            waiter = self.link.expect(
                lambda m: (
                    m.get_type() == "COMMAND_ACK"
                    and m.command == LOCKSTEP_COMMAND
                    and m.result_param2 >= target_ms
                )
            )
            sent = wall()
            self.link.send(grant)
            ack = self.link.wait(waiter, resend)
            tries += 1
            if ack is not None and tries == 1:
                self._round_trip += 0.125 * (wall() - sent - self._round_trip)
            resend = min(GRANT_RESEND, 2 * resend)  # backing off, as from a slow vehicle
        if ack is None:
            raise LinkLost(
                f"the lockstep vehicle did not reach {target_ms} ms within {GRANT_TIMEOUT:g} s"
            )
        return ack.result_param2

    def sleep_until(self, t: float) -> float:
        """Let the vehicle run to `t` (to the millisecond); never late."""
        target = math.ceil(t * 1000.0 - 1e-6)
        if target > round(self._t * 1000.0):
            self._t = self._grant(target) / 1000.0
        return 0.0

    def stamp(self, msg: Message) -> float:
        """A message's own vehicle time if it has one, else the time reached."""
        ms = getattr(msg, "time_boot_ms", None)
        return ms / 1000.0 if ms is not None else self._t

    def unix(self, t: float) -> float:
        """Unix time for the log: the wall time of the start plus vehicle time."""
        return self._unix0 + t
