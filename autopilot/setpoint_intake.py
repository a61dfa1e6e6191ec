"""Offboard setpoints on their way from a link to the commander: counted, held in lockstep
until the instant they are stamped with (`autopilot.lockstep`), decoded or refused
(`autopilot.offboard`), checked against the vehicle's limits when they are flown
(`autopilot.limits`, said on STATUSTEXT), and given to the commander, for which any valid
setpoint is proof of life, in every mode (as on PX4).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from autopilot.limits import SetpointLimits
from autopilot.lockstep import StampedSetpoints
from autopilot.offboard import decode_setpoint
from common.mavlink.dialect import Message, mavlink
from common.mavlink.links import Link
from common.mavlink.px4 import Px4Mode

if TYPE_CHECKING:
    from autopilot.endpoint import Px4Endpoint

__all__ = ["SETPOINTS", "SetpointIntake"]

log = logging.getLogger("hummingbird.vehicle")

SETPOINTS = (
    "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "SET_ATTITUDE_TARGET",
)
"""The offboard setpoint messages."""
AHEAD_MAX_MS = 10_000
"""[ms] In lockstep, a setpoint stamped farther ahead of the vehicle's time is refused (a
ground station sends a grant's worth, 200 ms, ahead; one stamped 2^32 - 1 ms would wait
49 days, and a flood of them would fill the memory)."""


class SetpointIntake:
    """The offboard setpoints one endpoint receives (counted in its `counters`)."""

    def __init__(self, endpoint: Px4Endpoint) -> None:
        self.ep = endpoint
        self.limits = SetpointLimits()
        self.stamped: StampedSetpoints | None = None
        """In lockstep (`serve_stamped()`): setpoints stamped ahead of the vehicle's time."""

    def serve_stamped(self) -> None:
        """Lockstep: hold setpoints stamped after the vehicle's time until that time."""
        self.stamped = StampedSetpoints()

    @property
    def pending(self) -> int:
        """Setpoints held for a later instant (lockstep), not yet applied or refused."""
        return len(self.stamped) if self.stamped is not None else 0

    def receive(self, msg: Message, link: Link) -> None:
        """An offboard setpoint: at once, or in lockstep at the time it is stamped with."""
        self.ep.counters.setpoints += 1
        if self.stamped is not None:
            ahead = msg.time_boot_ms - self.ep.now_ms
            if ahead > AHEAD_MAX_MS:
                self._refuse(msg, f"stamped {ahead / 1000:g} s ahead of the vehicle's time")
                return
            if self.stamped.hold(msg, link, self.ep.now_ms):
                return
        self.apply(msg)

    def apply_due(self) -> None:
        """Apply the held setpoints whose instant has come, in the order they fall due."""
        if self.stamped:
            for msg, _ in self.stamped.due(self.ep.now_ms):
                self.apply(msg)

    def apply(self, msg: Message) -> None:
        """Decode `msg` and give it to the commander, or count and say why it is refused."""
        ep = self.ep
        sp = decode_setpoint(msg, ep.state, ep.origin, ep.commander.home_alt_amsl)
        if isinstance(sp, str):
            self._refuse(msg, sp)
            return
        if ep.commander.mode == Px4Mode.OFFBOARD:  # what is flown, not what is primed
            cg = ep.backend.params.controller
            for notice in self.limits.check(sp, cg, ep.state.time):
                log.warning("%s", notice)
                ep.statustext(mavlink.MAV_SEVERITY_WARNING, notice)
        ep.commander.offboard_input(sp, ep.state.time)
        ep.counters.setpoints_applied += 1

    def _refuse(self, msg: Message, why: str) -> None:
        """Count a setpoint refused and say why (at most once a second)."""
        self.ep.counters.refused += 1
        self.ep.counters.setpoints_refused += 1
        self.ep.complain(f"{msg.get_type()} {why}")

    def log_summary(self) -> None:
        """Log what became of the setpoints that came, if any did."""
        n = self.ep.counters
        if n.setpoints:
            log.info(
                "offboard setpoints: %d came, %d applied, %d refused, %d pending; "
                "%d beyond a limit",
                n.setpoints,
                n.setpoints_applied,
                n.setpoints_refused,
                self.pending,
                self.limits.violations,
            )
