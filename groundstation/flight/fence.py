"""The ground station's geofence: a cylinder around home, checked against where the vehicle
is in flight and against a path before it is flown.

It is the mission's (`[safety]`) or the console's limit, tighter than the vehicle's own
(GF_MAX_HOR_DIST and GF_MAX_VER_DIST, which return it): crossing it aborts a mission (hold,
then land) or makes the console hold. One predicate, three users: the mission runner, the
console, and the path checks of mission files and the trajectory form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Geofence"]


@dataclass(frozen=True)
class Geofence:
    """`radius` [m] horizontally from home, `height` [m] above it."""

    radius: float
    height: float

    def breach(self, offset_enu: np.ndarray) -> str | None:
        """Why a point `offset_enu` from home (world ENU) is outside, or None."""
        distance = math.hypot(offset_enu[0], offset_enu[1])
        if distance > self.radius:
            return f"{distance:.1f} m from home (geofence radius {self.radius:g} m)"
        if offset_enu[2] > self.height:
            return f"{offset_enu[2]:.1f} m above home (geofence height {self.height:g} m)"
        return None

    def first_breach(self, path: np.ndarray) -> tuple[int, str] | None:
        """(index, why) of the first point of `path` (n x 3, from home) outside, or None."""
        distances = np.hypot(path[:, 0], path[:, 1])
        outside = np.nonzero((distances > self.radius) | (path[:, 2] > self.height))[0]
        if not len(outside):
            return None
        i = int(outside[0])
        why = self.breach(path[i])
        assert why is not None
        return i, why
