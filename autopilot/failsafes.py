"""The commander's watchers (PX4's failsafe checks): battery thresholds, the geofence, the
failsafe timeline (offboard setpoints or the position estimate lost), and the landing
detector's auto-disarms.

Each watcher keeps its own state and, given the vehicle's state and the commander's
parameters, says what happened: an `Alarm` to announce, with the `Response` the commander
must make (return, land), or nothing. They decide; the commander acts (`autopilot.commander`).
Time is the vehicle's clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum

import numpy as np

from autopilot.vehicle_backend import VehicleState
from common.mavlink.dialect import Severity
from common.mavlink.px4 import OffboardLossAction, Px4Mode
from sim.gains import CommanderParams

__all__ = [
    "Alarm",
    "BatteryLevel",
    "BatteryWatch",
    "Failsafe",
    "FailsafeTimer",
    "FenceWatch",
    "LandingWatch",
    "Response",
    "failsafe_alarm",
    "fence_configured",
    "offboard_loss_alarm",
    "outside_fence",
]

LEAVING = (Px4Mode.RTL, Px4Mode.LAND)
"""Modes already taking the vehicle down or home: a fence breach or critical battery
does not restart them."""


class Response(Enum):
    """What a watcher asks the commander to do."""

    RETURN = "return"
    LAND = "land"
    MOTORS_OFF = "motors off"


@dataclass(frozen=True)
class Alarm:
    """Something to announce (STATUSTEXT) and, maybe, to do about it."""

    severity: Severity
    text: str
    response: Response | None = None


class BatteryLevel(IntEnum):
    """Where the charge stands against BAT_LOW_THR, BAT_CRIT_THR and BAT_EMERGEN_THR."""

    OK = 0
    LOW = 1
    CRITICAL = 2
    EMERGENCY = 3


class Failsafe(Enum):
    """Why the commander holds in a failsafe (AUTO.LOITER, then COM_OBL_RC_ACT)."""

    OFFBOARD_LOSS = "offboard setpoints lost"
    POSITION_LOSS = "position estimate lost"


class BatteryWatch:
    """Each threshold is announced once, the first time the charge falls below it."""

    def __init__(self) -> None:
        self.level = BatteryLevel.OK

    def update(
        self, charge: float, params: CommanderParams, flying: bool, mode: Px4Mode
    ) -> Alarm | None:
        """The alarm of a threshold crossed now, if any (critical returns, emergency lands)."""
        p = params
        if charge < p.battery_emergency:
            level = BatteryLevel.EMERGENCY
        elif charge < p.battery_critical:
            level = BatteryLevel.CRITICAL
        elif charge < p.battery_warn:
            level = BatteryLevel.LOW
        else:
            level = BatteryLevel.OK
        if level <= self.level:
            return None
        self.level = level
        if level == BatteryLevel.LOW:
            return Alarm(Severity.WARNING, f"Low battery: {charge:.0%} remaining")
        if level == BatteryLevel.CRITICAL:
            act = flying and mode not in LEAVING
            return Alarm(
                Severity.CRITICAL,
                f"Critical battery: {charge:.0%}, returning",
                Response.RETURN if act else None,
            )
        act = flying and mode != Px4Mode.LAND
        return Alarm(
            Severity.EMERGENCY,
            f"Battery emergency: {charge:.0%}, landing",
            Response.LAND if act else None,
        )


def fence_configured(params: CommanderParams) -> bool:
    """A fence is kept: GF_MAX_HOR_DIST or GF_MAX_VER_DIST is set (0: that limit is off)."""
    return params.geofence_radius > 0 or params.geofence_height > 0


def outside_fence(offset_enu: np.ndarray, params: CommanderParams) -> bool:
    """`offset_enu` (from home) is past GF_MAX_HOR_DIST or GF_MAX_VER_DIST (0: off)."""
    p = params
    return (
        p.geofence_radius > 0 and math.hypot(offset_enu[0], offset_enu[1]) > p.geofence_radius
    ) or (p.geofence_height > 0 and offset_enu[2] > p.geofence_height)


class FenceWatch:
    """GF_MAX_HOR_DIST and GF_MAX_VER_DIST from home (0: off); a breach returns, once per
    excursion."""

    def __init__(self) -> None:
        self.breached = False

    def update(
        self, offset_enu: np.ndarray, params: CommanderParams, mode: Px4Mode
    ) -> Alarm | None:
        """The alarm of a breach that starts now, if any (`offset_enu`: from home)."""
        out = outside_fence(offset_enu, params)
        if out and not self.breached and mode not in LEAVING:
            self.breached = True
            return Alarm(Severity.CRITICAL, "Geofence breached: returning", Response.RETURN)
        if not out:
            self.breached = False
        return None


class FailsafeTimer:
    """A failsafe's timeline: it starts holding, and after COM_FAIL_ACT_T its action is due
    (once); a new request of the operator ends it."""

    def __init__(self) -> None:
        self.active: Failsafe | None = None
        self._since = 0.0
        self._acted = False

    def start(self, why: Failsafe, now: float) -> None:
        """The failsafe begins (the commander holds)."""
        self.active, self._since, self._acted = why, now, False

    def clear(self) -> None:
        """The failsafe is over."""
        self.active = None

    def action_due(self, now: float, hold_time: float) -> bool:
        """The hold is over and the action not yet taken (then it counts as taken)."""
        if self.active is None or self._acted or now - self._since < hold_time:
            return False
        self._acted = True
        return True


def offboard_loss_alarm(action: int) -> Alarm | None:
    """What COM_OBL_RC_ACT does after the hold; None: keep holding (position, altitude and
    stabilized modes need R/C, which this vehicle does not have; hold is hold)."""
    act = OffboardLossAction(action)
    if act == OffboardLossAction.RETURN:
        return Alarm(Severity.CRITICAL, "Failsafe: returning", Response.RETURN)
    if act == OffboardLossAction.LAND:
        return Alarm(Severity.CRITICAL, "Failsafe: landing", Response.LAND)
    if act in (OffboardLossAction.TERMINATE, OffboardLossAction.DISARM):
        return Alarm(Severity.EMERGENCY, "Failsafe: motors off", Response.MOTORS_OFF)
    return None


def failsafe_alarm(why: Failsafe, params: CommanderParams) -> Alarm | None:
    """What a failsafe does once its hold (COM_FAIL_ACT_T) is over."""
    if why == Failsafe.POSITION_LOSS:
        return Alarm(Severity.CRITICAL, "Failsafe: still no position, landing", Response.LAND)
    return offboard_loss_alarm(params.offboard_loss_action)


class LandingWatch:
    """The landing detector's verdicts over a flight: a landing after flying (announced),
    and the auto-disarms COM_DISARM_LAND (after landing) and COM_DISARM_PRFLT (armed but
    never taken off)."""

    def __init__(self) -> None:
        self._armed_at = 0.0
        self._landed_since: float | None = None
        self._flown = False

    def armed(self, now: float) -> None:
        """A new flight starts."""
        self._armed_at, self._landed_since, self._flown = now, None, False

    def update(self, st: VehicleState, params: CommanderParams) -> tuple[bool, str | None]:
        """(a landing after flight was detected now, why to disarm now or None)."""
        if not st.landed:
            self._flown = True
            self._landed_since = None
            return False, None
        touched_down = False
        if self._landed_since is None:
            self._landed_since = st.time
            touched_down = self._flown
        p = params
        if (
            self._flown
            and p.disarm_after_land > 0
            and st.time - self._landed_since >= p.disarm_after_land
        ):
            return touched_down, "landed"
        if (
            not self._flown
            and p.disarm_preflight > 0
            and st.time - self._armed_at >= p.disarm_preflight
        ):
            return touched_down, f"no take-off within {p.disarm_preflight:g} s"
        return touched_down, None
