"""The in-flight watch of a stream in offboard: between two steps of the flight, whether to
stop flying it, and why. The mission runner and the operator's console both ask it; what
each then does with a concern is its own (the runner aborts or fails the mission, the
console stops the trajectory or holds).

Checked in this order, the first concern found is the verdict:
- the link is lost: the vehicle's own failsafe (offboard loss: hold, then land) is all that
  is left, so the stream stops;
- the vehicle disarmed in flight: its motors stopped, or it handed itself to its R/C pilot
  (the bridge does when its loop stalls); it is not the ground station's any more;
- the vehicle left offboard on its own (a failsafe, another ground station, its pilot),
  once it has been seen in offboard (before that, the stream is still leading in);
- the geofence (`Geofence`, from home);
- the horizontal speed limit.
A reason the vehicle gave (its STATUSTEXT) is quoted when it came with the change: at most
`REASON_AGE` before the heartbeat that showed it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from common.mavlink.px4 import Px4Mode
from groundstation.flight.fence import Geofence
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import LinkState

__all__ = ["REASON_AGE", "Concern", "FlightWatch", "Verdict"]

REASON_AGE = 2.0
"""[s] A STATUSTEXT this much older than the heartbeat that showed the change at most may
say why it happened."""


class Concern(Enum):
    """Why the stream should stop."""

    LINK_LOST = "link lost"
    DISARMED = "disarmed in flight"
    LEFT_OFFBOARD = "left offboard"
    GEOFENCE = "geofence"
    SPEED = "speed limit"


@dataclass(frozen=True)
class Verdict:
    """A concern, and what to say of it."""

    concern: Concern
    reason: str


class FlightWatch:
    """The watch over one stream: `fence` and `max_speed` [m/s] from `home` (world ENU)."""

    def __init__(self, fence: Geofence, max_speed: float, home: np.ndarray) -> None:
        self.fence = fence
        self.max_speed = max_speed
        self.home = np.asarray(home, dtype=float).copy()
        self.seen_offboard = False
        """The vehicle has flown this stream in offboard: leaving it is a concern."""

    def check(self, tel: VehicleTelemetry, link: LinkState) -> Verdict | None:
        """The verdict on the vehicle now, or None to fly on."""
        if link == LinkState.LOST:
            return Verdict(Concern.LINK_LOST, "link lost")
        if not tel.armed:
            return Verdict(Concern.DISARMED, f"the vehicle disarmed in flight ({why(tel)})")
        if tel.mode == Px4Mode.OFFBOARD:
            self.seen_offboard = True
        elif self.seen_offboard:
            mode = tel.mode.label if tel.mode else "?"
            return Verdict(Concern.LEFT_OFFBOARD, f"the vehicle left offboard ({mode}: {why(tel)})")
        breach = self.fence.breach(tel.pos_enu - self.home)
        if breach is not None:
            return Verdict(Concern.GEOFENCE, f"geofence: {breach}")
        speed = math.hypot(tel.vel_enu[0], tel.vel_enu[1])
        if speed > self.max_speed:
            return Verdict(
                Concern.SPEED, f"speed {speed:.1f} m/s over the limit ({self.max_speed:g} m/s)"
            )
        return None


def why(tel: VehicleTelemetry) -> str:
    """The vehicle's own reason for its last change of state, if one came with it."""
    recent = [t for t in list(tel.texts) if t.time >= tel.heartbeat_time - REASON_AGE]
    return recent[-1].text if recent else "no reason given"
