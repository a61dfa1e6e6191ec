"""What a flight did: how it ended, its checks, its samples and the stream's timing.

Made by the mission runner, written by the flight log (`groundstation.flight.flight_log`),
printed by `groundstation fly` (`groundstation.commands.fly_progress`) and shown by the
console's mission panel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from groundstation.flight.streamer import StreamStats
from groundstation.mission.checks import CheckResult

__all__ = ["FlightResult", "Outcome"]


class Outcome(Enum):
    """How a flight ended."""

    COMPLETED = "completed"  # flown and landed; the checks say if it passed
    ABORTED = "aborted"  # stopped early (operator or a safety limit), landed
    FAILED = "failed"  # link or vehicle failure


@dataclass
class FlightResult:
    """What a flight did."""

    outcome: Outcome = Outcome.FAILED
    reason: str = ""
    checks: list[CheckResult] = field(default_factory=list)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s from the path's start
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    references: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    stream: StreamStats | None = None
    flight_time: float = 0.0
    path_start_unix: float | None = None
    """When the path began, on the log's clock (unix seconds), for `groundstation report`."""
    home_enu: tuple[float, float, float] | None = None
    """Where the path is relative to (where the vehicle armed), world ENU."""
    params_set: dict[str, float] = field(default_factory=dict)
    """The mission's [params] set on the vehicle for the flight."""
    params_kept: list[str] = field(default_factory=list)
    """The parameters not put back afterwards, the mission's or those an experiment set (a
    lost link, a refusal): the vehicle still has the flight's value."""
    experiment: dict[str, Any] = field(default_factory=dict)
    """What an experiment flown in the mission's place found (`tune`'s result, as JSON),
    for the summary; empty for a mission."""

    @property
    def passed(self) -> bool:
        """Completed, and every check within its limit."""
        return self.outcome == Outcome.COMPLETED and all(c.passed for c in self.checks)
