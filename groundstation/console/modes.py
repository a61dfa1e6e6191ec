"""What the console is doing with its vehicle, as one state with its transitions written
in one place (PX4's arming state machine in shape: a table of what may follow what, one
`transition` that refuses the rest and logs why).

    DISCONNECTED -> CONNECTING -> READY
    READY        -> TRAJECTORY (a trajectory streams: its lead-in, then in offboard)
                 -> LEAVING    (a hold: the console's own switch out of offboard)
                 -> LANDING, RETURNING (asked for: no trajectory starts until a hold or a
                                        take-off, since its OFFBOARD would cancel them)
                 -> MISSION    (a mission flies in a thread of its own)
    TRAJECTORY   -> LEAVING, LANDING, RETURNING, READY (stopped: the watch, a kill, the link)
    LEAVING      -> READY (done), or back where it was (refused)
    LANDING, RETURNING -> LEAVING (a hold), each other, READY (a take-off, a kill), or back
    MISSION      -> READY
    any          -> CLOSED

The console's flight watch (`groundstation.flight.watch`) runs in TRAJECTORY only: while the
console leaves offboard itself, the vehicle leaving it is no concern.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Collection
from enum import Enum

__all__ = ["TRANSITIONS", "Mode", "ModeMachine"]

log = logging.getLogger("hummingbird.operator")


class Mode(Enum):
    """The console's mode."""

    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    READY = "ready"
    TRAJECTORY = "flying a trajectory"
    LEAVING = "leaving offboard"
    LANDING = "landing"
    RETURNING = "returning"
    MISSION = "flying a mission"
    CLOSED = "closed"


_GOING_DOWN = {Mode.LEAVING, Mode.LANDING, Mode.RETURNING, Mode.READY, Mode.CLOSED}
TRANSITIONS: dict[Mode, frozenset[Mode]] = {
    Mode.DISCONNECTED: frozenset({Mode.CONNECTING, Mode.CLOSED}),
    Mode.CONNECTING: frozenset({Mode.READY, Mode.DISCONNECTED, Mode.CLOSED}),
    Mode.READY: frozenset(
        {Mode.TRAJECTORY, Mode.LEAVING, Mode.LANDING, Mode.RETURNING, Mode.MISSION, Mode.CLOSED}
    ),
    Mode.TRAJECTORY: frozenset(
        {Mode.TRAJECTORY, Mode.LEAVING, Mode.LANDING, Mode.RETURNING, Mode.READY, Mode.CLOSED}
    ),
    Mode.LEAVING: frozenset(
        {Mode.READY, Mode.TRAJECTORY, Mode.LANDING, Mode.RETURNING, Mode.LEAVING, Mode.CLOSED}
    ),
    Mode.LANDING: frozenset(_GOING_DOWN | {Mode.TRAJECTORY}),
    Mode.RETURNING: frozenset(_GOING_DOWN | {Mode.TRAJECTORY}),
    Mode.MISSION: frozenset({Mode.READY, Mode.CLOSED}),
    Mode.CLOSED: frozenset(),
}
"""What may follow each mode. Back to TRAJECTORY from LEAVING, LANDING or RETURNING only
when the vehicle refused the switch that would have ended it."""


class ModeMachine:
    """The console's one mode, thread-safe: the UI's workers and the driver thread share it."""

    def __init__(self) -> None:
        self._mode = Mode.DISCONNECTED
        self._lock = threading.Lock()

    @property
    def mode(self) -> Mode:
        """The mode now."""
        return self._mode

    def transition(self, new: Mode, why: str, when: Collection[Mode] | None = None) -> Mode | None:
        """Go to `new` if the table allows it from the mode now (and the mode now is one of
        `when`, if given: a step that is right only if nothing changed meanwhile); the mode
        it left (to go back to, should what the step was for be refused), or None if it did
        not go. A step the table does not allow is a fault of the console's, and logged."""
        with self._lock:
            old = self._mode
            if when is not None and old not in when:
                return None
            if new not in TRANSITIONS[old]:
                log.error("mode %s -> %s refused (%s)", old.value, new.value, why)
                return None
            self._mode = new
        if new != old:
            log.info("mode %s -> %s: %s", old.value, new.value, why)
        return old
