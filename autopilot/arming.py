"""The commander's arm state (PX4's `ArmStateMachine`): disarmed, armed, or released to the
R/C pilot, and the one function that changes it.

The arm state is one field, `ArmStateMachine.state`, changed only by `transition`: it makes
the moves that `TRANSITIONS` lists and refuses any other (logged, nothing changed); asked
for the state it is in, it stays (PX4's TRANSITION_NOT_CHANGED). When to move is the
commander's decision (`autopilot.commander`: an arm request and its checks, a
disarm, a kill, a release to the R/C pilot), and so is the answer to a request with nothing
to change (an arm when armed is accepted as it is, as on PX4); the pre-arm checks are the
commander's.
"""

from __future__ import annotations

import logging
from enum import Enum

__all__ = ["TRANSITIONS", "ArmState", "ArmStateMachine"]

log = logging.getLogger("hummingbird.vehicle")


class ArmState(Enum):
    """Whether the commander flies the vehicle, and if not, how it stopped."""

    DISARMED = "disarmed"
    """Motors off: never started, or stopped here (a disarm, a kill, a failsafe's, a
    termination)."""
    ARMED = "armed"
    """The commander flies the vehicle."""
    RELEASED = "released"
    """Disarmed here without a motor stopped: the vehicle let go (an arm that came to
    nothing, or control handed to its R/C pilot); commanding again takes a new arm."""


TRANSITIONS: dict[tuple[ArmState, ArmState], str] = {
    (ArmState.DISARMED, ArmState.ARMED): "an arm",
    (ArmState.RELEASED, ArmState.ARMED): "an arm: a take-over from the R/C pilot",
    (ArmState.ARMED, ArmState.DISARMED): "a disarm, kill, failsafe or termination",
    (ArmState.ARMED, ArmState.RELEASED): "a release: the motors left as they are",
}
"""Every move the arm state makes, and what makes it."""


class ArmStateMachine:
    """The arm state and its one transition function."""

    def __init__(self) -> None:
        self.state = ArmState.DISARMED

    def transition(self, to: ArmState, why: str) -> bool:
        """Move to `to` (for `why`, which the log says): True if it did; False, the state
        unchanged, if it is there already or `TRANSITIONS` has no such move (refused)."""
        if to is self.state:
            return False
        if (self.state, to) not in TRANSITIONS:
            log.warning("arm state %s to %s refused (%s)", self.state.value, to.value, why)
            return False
        log.debug("arm state %s to %s: %s", self.state.value, to.value, why)
        self.state = to
        return True
