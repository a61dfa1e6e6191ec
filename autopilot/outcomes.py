"""What the commander answers and announces: a request's `Outcome` (the MAV_RESULT the
endpoint acknowledges, and the reason of a refusal) and the `Event`s the endpoint turns
into STATUSTEXT or mission messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from common.mavlink.dialect import Severity, mavlink

__all__ = ["ACCEPTED", "DENIED", "REJECTED", "Event", "EventKind", "Outcome", "accepted"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED


@dataclass(frozen=True)
class Outcome:
    """A request's result (MAV_RESULT) and, if refused, why."""

    result: int
    reason: str = ""

    @property
    def ok(self) -> bool:
        """Accepted."""
        return self.result == ACCEPTED


def accepted() -> Outcome:
    """The outcome of a request taken."""
    return Outcome(ACCEPTED)


class EventKind(Enum):
    """How the endpoint announces an event."""

    TEXT = "text"  # a STATUSTEXT
    REACHED = "reached"  # MISSION_ITEM_REACHED of item `seq`
    CURRENT = "current"  # MISSION_CURRENT


@dataclass(frozen=True)
class Event:
    """A state change or refusal to announce (STATUSTEXT), or a mission report."""

    severity: Severity
    text: str
    kind: EventKind = EventKind.TEXT
    seq: int = -1
