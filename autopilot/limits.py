"""The vehicle's own limits on what an offboard setpoint asks for: horizontal speed, climb
and descent rate, and tilt, whatever the ground station sends.

The controllers limit every setpoint (`sim.control.cascade`: the speed loop's input, the
sliding mode's climb term, the attitude command), as PX4's do, silently. This watcher also
says so, which PX4 does not: the operator should know that the vehicle is not flying what
was asked. A setpoint beyond a limit counts as a violation, and a violation's first setpoint
is said on STATUSTEXT (WARNING): once as it begins, then again only once setpoints back
within that limit have come between, and never more than once a second of vehicle time per
limit, so that a 50 Hz stream beyond a limit is one line, not fifty a second. Every
setpoint beyond a limit is counted (`SetpointLimits.violations`, logged when the vehicle
stops). The quantities are the cascade's: the norm of the horizontal velocity components
that are set, the vertical one, and the norm of an attitude's roll and pitch.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.gains import ControllerGains
from sim.rotation import euler_from_quat
from sim.setpoint import KIND_ATTITUDE, KIND_LOCAL, SETPOINT_DTYPE

__all__ = ["FARTHEST", "FASTEST", "SetpointLimits"]

FARTHEST = 10_000.0
"""[m] No target of this vehicle's is farther than this from its origin, nor higher or lower:
an offboard setpoint, a take-off altitude, a reposition or a mission item beyond is absurd
and refused (the ground station bounds a mission file's coordinates the same)."""
FASTEST = 50.0
"""[m/s] Nor is any speed asked of it faster (its own limit, MPC_XY_VEL_MAX, is 20 at most)."""
REPEAT_AFTER = 1.0
"""The least vehicle time between two notices of the same limit [s]."""


_FIELDS: Any = SETPOINT_DTYPE.fields  # name -> (dtype, byte offset)
_KIND, _VEL = (_FIELDS[name][1] // 8 for name in ("kind", "vel"))
"""Where a setpoint's kind and velocity are among its floats."""


def _beyond(sp: np.ndarray, cg: ControllerGains) -> dict[str, str]:
    """What setpoint `sp` (a one-element array) asks beyond the limits of `cg`, by limit:
    the notice to give."""
    found: dict[str, str] = {}
    flat = sp.view(np.float64).tolist()  # plain floats: a record's fields cost 0.3 us each
    kind = flat[_KIND]
    if kind == KIND_LOCAL:
        vx, vy, vz = flat[_VEL : _VEL + 3]
        speed = math.hypot(*(v for v in (vx, vy) if math.isfinite(v)))  # 0 if neither set
        if speed > cg.vel_xy_max:  # NaN (not set) compares False
            found["speed"] = f"Offboard speed {speed:.1f} m/s limited to {cg.vel_xy_max:g} m/s"
        if vz > cg.vel_z_max_up:
            found["climb"] = f"Offboard climb {vz:.1f} m/s limited to {cg.vel_z_max_up:g} m/s"
        if -vz > cg.vel_z_max_down:
            found["descent"] = (
                f"Offboard descent {-vz:.1f} m/s limited to {cg.vel_z_max_down:g} m/s"
            )
    elif kind == KIND_ATTITUDE:
        roll, pitch, _ = euler_from_quat(sp[0]["q"])
        tilt = math.degrees(math.hypot(roll, pitch))
        if tilt > cg.tilt_max_deg:
            found["tilt"] = f"Offboard tilt {tilt:.0f} deg limited to {cg.tilt_max_deg:g} deg"
    return found


class SetpointLimits:
    """Watches offboard setpoints against the controller's limits (see the module's text)."""

    def __init__(self) -> None:
        self.violations = 0
        """Setpoints that asked beyond a limit."""
        self._active: set[str] = set()
        self._said: dict[str, float] = {}

    def check(self, sp: np.ndarray, cg: ControllerGains, now: float) -> list[str]:
        """Count `sp` if it asks beyond a limit of `cg`; the notices to give now [at vehicle
        time `now`, s]."""
        found = _beyond(sp, cg)
        if found:
            self.violations += 1
        notices = []
        for limit, text in found.items():
            if limit not in self._active and now - self._said.get(limit, -math.inf) >= REPEAT_AFTER:
                self._said[limit] = now
                self._active.add(limit)
                notices.append(text)
        self._active &= found.keys()
        return notices
