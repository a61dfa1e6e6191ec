"""What the bridge may do with the real vehicle beyond its own start and stop
(`BridgeSafety`), and the checks an arm must pass: the serial link, a fresh LL_STATUS in a
flightMode the bridge may command (`bridge.llp_mode`), a passed props-off check that the
live LLP matches (`bridge.check_file`), and for a take-over the operator's leave and a
position to hold.
"""

from __future__ import annotations

from dataclasses import dataclass

from asctec.packets import LLStatus
from bridge.check_file import CheckFile
from bridge.llp_mode import mode_problem

__all__ = ["BridgeSafety"]


@dataclass(frozen=True)
class BridgeSafety:
    """What the bridge may do with the vehicle beyond its own start and stop."""

    check: CheckFile | None = None
    """The vehicle's props-off check; None: arming is refused unless `unchecked`."""
    unchecked: bool = False
    """Fly without a props-off check (loud: the bridge says so on every arm)."""
    allow_takeover: bool = False
    """A forced arm over motors the R/C started takes over at the current height."""

    def arm_problem(
        self, link_lost: bool, status: LLStatus | None, ack_code: int | None
    ) -> str | None:
        """Why the bridge may not arm (None: it may): `status` the fresh LL_STATUS (None:
        none), `ack_code` the live LLP's acknowledge byte (None: not seen yet)."""
        if link_lost:
            return "no serial link to the LLP"
        if status is None:
            return "no LL_STATUS from the LLP"
        problem = mode_problem(status.flight_mode)
        if problem is not None:
            return problem
        if self.check is None:
            if self.unchecked:
                return None
            return "no props-off check of this vehicle (bridge --check-file, or --unchecked)"
        return self.check.problem() or self.check.mismatch(ack_code, status.flight_mode)

    def takeover_problem(self, position_ok: bool) -> str | None:
        """Why an arm may not take over motors the R/C started (None: it may);
        `position_ok`: the bridge has a position to hold."""
        if not self.allow_takeover:
            return "the R/C pilot has the motors (take-over needs bridge --allow-takeover)"
        if not position_ok:
            return "no position estimate to take over with"
        return None
