"""Which LLP packets the bridge polls in each serial cycle, and how fast it cycles, so that
the replies fit the baud rate.

Each cycle sends a CTRL_INPUT (17 bytes, answered by a 5-byte acknowledge) and one poll (6
bytes). The replies: IMU_CALCDATA (103 bytes) every cycle, GPS_DATA (55) once per fix of the
5 Hz receiver, LL_STATUS (27) at 2 Hz on the ground, and at `STATUS_FAST_HZ` or more while
the bridge flies the vehicle (a serial switch flicked off for 0.1 s is seen: the bridge lets
go), while the motors are being started or stopped, or while a reply is overdue (lost on
the line); RC_DATA (45) with it while the R/C pilot flies (1.6 % of 57600 baud).
8N1 carries baud/10 bytes a second; the cycle rate is the fastest of `RATES` whose
vehicle-to-host load in flight stays under `LOAD_LIMIT` (headroom for jitter and a radio's
overhead): 25 Hz at 57600 baud (59 %; 40 Hz would need 87 %: on a pty paced at the baud
the IMU replies then came late behind the status and GPS frames, the commands fell on old
samples and a climb failed), 50 Hz at 115200 (53 %) (the ground station's setpoint rate;
faster would only send the same setpoint twice).

GPS_DATA is asked for when a fix is due (`FixTracker`), not on a fixed 5 Hz phase: polled
blindly, a fix can wait up to 200 ms in the LLP before it is read, on top of the receiver's
own latency, and the speed loop (tuned for the paper's delay L of about 0.5 s, Table II)
rings when the delay grows by that much. Measured on the modelled line: blind 5 Hz polling
flew one lap of the rectangle with 0.54 m error at one phase and diverged (3.1 m) at
another; the tracked phase flies both.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from asctec.packets import GpsData, ImuCalcData, LLStatus, Packet, RcData

__all__ = ["LOAD_LIMIT", "FixTracker", "PollSchedule", "frame_bytes"]

RATES = (50, 40, 25, 20, 10)
LOAD_LIMIT = 0.85
ACK_BYTES = 5
GPS_HZ = 5.0
GPS_POLLS_PER_FIX = 1.25  # locked: one per fix, and a drift probe every fifth
STATUS_HZ = 2.0
STATUS_FAST_HZ = 12.5
"""[Hz] The least LL_STATUS rate in flight: its period (80 ms or less) fits inside a 0.1 s
flick of the serial switch, whatever its phase."""


def frame_bytes(cls: type[Packet]) -> int:
    """A packet's frame on the wire: 11 bytes of framing around the struct."""
    return cls.size() + 11


def status_every(rate: float) -> int:
    """Cycles between LL_STATUS polls in flight at a cycle `rate`: `STATUS_FAST_HZ` or
    more."""
    return max(1, math.floor(rate / STATUS_FAST_HZ))


def downlink_load(rate: float, baud: int, status_hz: float | None = None) -> float:
    """Fraction of the vehicle-to-host bandwidth used at a cycle rate in flight (with
    LL_STATUS every `status_every` cycles, unless `status_hz` is given)."""
    status_hz = rate / status_every(rate) if status_hz is None else status_hz
    per_s = (
        rate * (frame_bytes(ImuCalcData) + ACK_BYTES)
        + GPS_POLLS_PER_FIX * GPS_HZ * frame_bytes(GpsData)
        + status_hz * frame_bytes(LLStatus)
    )
    return per_s / (baud / 10.0)


@dataclass
class PollSchedule:
    """The request mask of each cycle, decimating the slow packets."""

    baud: int
    rate: float = 0.0

    def __post_init__(self) -> None:
        if not self.rate:
            fitting = [r for r in RATES if downlink_load(r, self.baud) <= LOAD_LIMIT]
            if not fitting:
                raise ValueError(
                    f"{self.baud} baud is too slow for the bridge: even "
                    f"{RATES[-1]} Hz polling needs "
                    f"{downlink_load(RATES[-1], self.baud):.0%} of it"
                )
            self.rate = float(fitting[0])
        self._status_every = max(1, round(self.rate / STATUS_HZ))
        self._status_fast_every = status_every(self.rate)

    @property
    def load(self) -> float:
        """The downlink load of this schedule in flight."""
        return downlink_load(self.rate, self.baud)

    def mask(self, cycle: int, gps: bool, status_fast: bool = False, rc: bool = False) -> int:
        """The poll mask of cycle number `cycle`; `gps`: ask for GPS_DATA too; `rc`: RC_DATA
        with LL_STATUS (while the R/C pilot flies: the throttle a take-over starts from)."""
        m = ImuCalcData.REQUEST
        if gps:
            m |= GpsData.REQUEST
        every = self._status_fast_every if status_fast else self._status_every
        if cycle % every == 0:
            m |= LLStatus.REQUEST | (RcData.REQUEST if rc else 0)
        return m


class FixTracker:
    """When to ask for GPS_DATA so that each new fix is read within a cycle of the receiver
    making it, at little more than one poll per fix.

    GPS_DATA carries no time stamp: a new fix is known only by its content changing. A fix
    whose change was bracketed by two polls at most `BRACKET` cycles apart fixes the
    receiver's phase; the next poll then goes one fix period later (locked), and every
    `PROBE_EVERY`-th fix one cycle earlier as well, to see the phase drift. A poll that
    finds the old fix is repeated the next cycle. A receiver that repeats itself (or is
    absent) is polled once per period. Replies come in order, so each GPS reply belongs to
    the oldest GPS poll not yet answered."""

    BRACKET = 2.5
    PROBE_EVERY = 5

    def __init__(self, cycle: float, period: float = 1.0 / GPS_HZ) -> None:
        self.cycle = cycle
        self.period = period
        self.next_due = -math.inf
        self.locked = False
        self._asked: deque[float] = deque(maxlen=8)  # GPS polls not yet answered
        self._last: tuple[int, ...] | None = None
        self._last_poll = -math.inf  # the poll answered before the latest one
        self._last_new = -math.inf
        self._fixes = 0

    def wanted(self, now: float) -> bool:
        """Ask for GPS_DATA in the poll going out at `now`? (Records the poll if so.)"""
        if now + 1e-9 < self.next_due:
            return False
        self._asked.append(now)
        self.next_due = now + self.period  # until a reply says otherwise
        return True

    def seen(self, packet: GpsData) -> None:
        """A GPS_DATA reply arrived."""
        fix = (packet.latitude, packet.longitude, packet.height, packet.speed_x, packet.speed_y)
        polled = self._asked.popleft() if self._asked else self._last_poll + self.cycle
        c, period = self.cycle, self.period
        if fix != self._last:
            # the change was caught between two close polls, or at the first poll of a
            # locked phase (which is as good: the last fix was bracketed a period ago)
            bracketed = polled - self._last_poll <= self.BRACKET * c or (
                self.locked and polled - self._last_new <= period + c
            )
            self._last, self._last_new = fix, polled
            self._fixes += 1
            self.locked = bracketed
            if not bracketed:
                ahead = 2.5 * c  # find the phase: start asking before it is due
            elif self._fixes % self.PROBE_EVERY == 0:
                ahead = 1.5 * c  # a check that the phase has not drifted earlier
            else:
                ahead = 0.5 * c
            self.next_due = polled + period - ahead
        elif polled - self._last_new < 1.5 * period:
            self.next_due = polled + c - 1e-6  # not yet: ask again next cycle
        else:
            self.locked = False  # the receiver repeats itself
            self.next_due = polled + period
        self._last_poll = polled
