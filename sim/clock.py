"""Pacing simulated time against the wall clock: real time, N times real time, or as fast
as the CPU allows.

The vehicle itself has no clock (its time is its step count); whoever runs it asks a `Pacer`
to wait until the wall clock has caught up with the simulated time it is about to reach.
Schedules are absolute (start wall time + simulated time / speed), so pacing never drifts.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

__all__ = ["Pacer"]


class Pacer:
    """Waits so that simulated time advances at `speed` times the wall clock.

    `clock` and `sleep` are injectable (monotonic seconds and a sleep function) for tests.
    """

    def __init__(
        self,
        speed: float = 1.0,
        *,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not speed > 0:
            raise ValueError("speed must be positive")
        self.speed = float(speed)
        self._clock = clock
        self._sleep = sleep
        self._origin: tuple[float, float] | None = None  # (wall, sim) at the start

    @property
    def fast(self) -> bool:
        """True when running as fast as possible (no waiting at all)."""
        return math.isinf(self.speed)

    def restart(self, sim_time: float) -> None:
        """Take the current wall time as the schedule's origin for `sim_time`."""
        self._origin = (self._clock(), sim_time)

    def wall_due(self, sim_time: float) -> float:
        """The wall-clock time at which `sim_time` is due."""
        if self._origin is None:
            self.restart(sim_time)
        assert self._origin is not None
        wall0, sim0 = self._origin
        return wall0 + (sim_time - sim0) / self.speed

    def wait_until(self, sim_time: float) -> float:
        """Sleep until `sim_time` is due; returns how late the wall clock already was [s]."""
        if self.fast:
            return 0.0
        remaining = self.wall_due(sim_time) - self._clock()
        if remaining > 0:
            self._sleep(remaining)
            return 0.0
        return -remaining
