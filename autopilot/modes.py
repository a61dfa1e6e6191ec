"""Flight modes on the commander's side (PX4's `UserModeIntention`): what each mode needs,
the mode now, and the mode a disarm returns to.

`ModeIntention` holds the mode and announces every change ("Mode AUTO.LOITER"); the
commander (`autopilot.commander`) decides which mode to enter, `enter` for its own
(a failsafe's hold, a landing), `choose` for the user's, which PX4 keeps for after the
next disarm.
"""

from __future__ import annotations

from collections.abc import Callable

from common.mavlink.dialect import Severity
from common.mavlink.px4 import Px4Mode

__all__ = ["NO_ARMING_MODES", "NO_RC_MODES", "PLAN_MODES", "POSITION_MODES", "ModeIntention"]

NO_RC_MODES = {Px4Mode.MANUAL, Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.ACRO}
"""Modes flown with R/C sticks: refused, the endpoint takes no R/C input."""
POSITION_MODES = {
    Px4Mode.POSCTL,
    Px4Mode.LOITER,
    Px4Mode.MISSION,
    Px4Mode.RTL,
    Px4Mode.TAKEOFF,
    Px4Mode.OFFBOARD,
}
"""Modes that fly to positions or speeds: refused without a position estimate."""
PLAN_MODES = {Px4Mode.OFFBOARD, Px4Mode.TAKEOFF, Px4Mode.MISSION, Px4Mode.LAND, Px4Mode.RTL}
"""Modes that fly a plan or a stream, not a hold: a vehicle taken over in the air (a forced
arm after a release to the R/C) leaves them for AUTO.LOITER, where it is."""
NO_ARMING_MODES = {Px4Mode.LAND, Px4Mode.RTL}
"""Modes PX4 refuses to arm in (`mode_req_prevent_arming`: Land, Return, and others this
vehicle does not have); a disarm leaves them for the mode after disarming."""


class ModeIntention:
    """The flight mode now, and the one a disarm returns to."""

    def __init__(self, mode: Px4Mode, say: Callable[[Severity, str], None]) -> None:
        self.mode = mode
        self.after_disarm = mode
        """The last mode the user chose that allows arming: where a disarm returns (PX4's
        `UserModeIntention::onDisarm`, `_nav_state_after_disarming`)."""
        self._say = say

    def enter(self, mode: Px4Mode) -> None:
        """Switch to `mode` (announced if it is a change)."""
        if mode != self.mode:
            self.mode = mode
            self._say(Severity.INFO, f"Mode {mode.label}")

    def choose(self, mode: Px4Mode) -> None:
        """Enter a mode the user asked for (not a failsafe's); PX4 keeps it for after a
        disarm unless it prevents arming or is a take-off."""
        self.enter(mode)
        if mode not in NO_ARMING_MODES and mode != Px4Mode.TAKEOFF:
            self.after_disarm = mode

    def disarmed(self) -> None:
        """The vehicle was disarmed: back to the mode the user chose last."""
        self.enter(self.after_disarm)
