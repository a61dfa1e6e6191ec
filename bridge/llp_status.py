"""What the LLP's newest LL_STATUS tells the bridge: whether it is fresh, whether the motors
turn, whether its flightMode lets the bridge command (`bridge.llp_mode`), the battery, and,
for the operator, each change of the flightMode bits.

LL_STATUS is the only report of the motors, polled at 2 Hz (faster while a reply is
`overdue` or the motor switch works); one older than `STATUS_STALE` says nothing.
"""

from __future__ import annotations

from collections.abc import Callable

from asctec.packets import LLStatus
from bridge.llp_link import LlpLink
from bridge.llp_mode import (
    ACC,
    EMERGENCY,
    MODE_MASK,
    SERIAL_ACTIVE,
    describe,
    mode_problem,
    sensor_faults,
)

__all__ = ["STATUS_OVERDUE", "STATUS_STALE", "LlpStatus"]

STATUS_STALE = 1.5
"""LL_STATUS older than this [s] says nothing: the motors count as stopped."""
STATUS_OVERDUE = 0.6
"""[s] LL_STATUS older than this (its 2 Hz reply missed) is polled at 10 Hz until one comes:
the ten polls before `STATUS_STALE` would all have to be lost."""


class LlpStatus:
    """The newest LL_STATUS on `link`, judged at `clock`'s time."""

    def __init__(self, link: LlpLink, clock: Callable[[], float]) -> None:
        self.link = link
        self.clock = clock
        self._bits: int | None = None  # the flightMode bits the operator was last told

    def newest(self) -> tuple[float, LLStatus] | None:
        """(when it arrived, the status), however old."""
        return self.link.latest(LLStatus)

    def fresh(self) -> LLStatus | None:
        """The newest status, None if there is none younger than `STATUS_STALE`."""
        status = self.newest()
        if status is None or self.clock() - status[0] >= STATUS_STALE:
            return None
        return status[1]

    def motors(self) -> bool | None:
        """A fresh status says the motors turn, or not; None when there is no fresh one."""
        status = self.fresh()
        return None if status is None else bool(status.motors_on)

    def overdue(self, now: float) -> bool:
        """No status for `STATUS_OVERDUE` at `now`: poll for one at the fast rate."""
        status = self.newest()
        return status is None or now - status[0] > STATUS_OVERDUE

    def rc_ok(self, now: float) -> bool:
        """A fresh status at `now` without the emergency bit: the R/C link is up."""
        status = self.newest()
        return (
            status is not None
            and now - status[0] < STATUS_STALE
            and not status[1].flight_mode & EMERGENCY
        )

    def mode_problem(self) -> str | None:
        """Why the newest flightMode forbids commanding (None: it does not, or no status)."""
        status = self.newest()
        return mode_problem(status[1].flight_mode) if status is not None else None

    def sensor_faults(self) -> int:
        """The SYS_STATUS sensor bits the newest flightMode says are failing (0: none, or
        no status)."""
        status = self.newest()
        return sensor_faults(status[1].flight_mode & 0xFFFF) if status is not None else 0

    def acc_mode(self) -> bool:
        """The newest status says acc mode (its thrust stick is a thrust)."""
        status = self.newest()
        return status is not None and status[1].flight_mode & MODE_MASK == ACC

    def volts(self) -> float:
        """The battery [V] by the newest status (0: none)."""
        status = self.newest()
        return status[1].battery_voltage_1 * 1e-3 if status else 0.0

    def mode_news(self) -> tuple[bool, str] | None:
        """(whether it forbids commanding, flightMode in words) when its bits changed since
        last asked; the serial-active bit is left out: it follows the bridge's commands."""
        status = self.newest()
        if status is None:
            return None
        bits = status[1].flight_mode & 0xFFFF & ~SERIAL_ACTIVE
        if bits == self._bits:
            return None
        self._bits = bits
        return mode_problem(bits) is not None, f"LLP: {describe(bits)}"
