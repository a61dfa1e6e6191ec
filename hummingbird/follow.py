"""A trajectory as the setpoint function that `sim.offline.fly` samples: what the ground
station would stream for it, without the ground station."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from common.frames import Vector
from groundstation.flight.player import TrajectoryPlayer
from groundstation.trajectories import Trajectory
from sim.setpoint import local_setpoint

__all__ = ["follow"]


def follow(
    trajectory: Trajectory, start: float = 0.0, home: Vector = (0.0, 0.0, 0.0)
) -> Callable[[float], np.ndarray]:
    """The setpoint at vehicle time t [s] of `trajectory` begun at `start`, relative to
    `home` (world ENU): position, velocity and acceleration feed-forward and heading, as
    `groundstation fly` streams a mission's path; before `start` its first point, after
    its end its last."""
    player = TrajectoryPlayer(trajectory, np.asarray(home, dtype=float), start)

    def setpoint(t: float) -> np.ndarray:
        sp = player.reference(t)
        return local_setpoint(pos=sp.pos, vel=sp.vel, acc=sp.acc, yaw=sp.yaw)

    return setpoint
