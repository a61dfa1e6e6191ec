"""Trajectories: pure functions of time giving the setpoint to fly (see `base`)."""

from groundstation.trajectories.base import Setpoint, Trajectory, TrajectoryError
from groundstation.trajectories.circle import Circle
from groundstation.trajectories.excite import Excite
from groundstation.trajectories.path import Path
from groundstation.trajectories.rectangle import Rectangle
from groundstation.trajectories.simple import AltitudeStep, GoTo, Hover, Landing, Takeoff
from groundstation.trajectories.waypoints import Waypoints

__all__ = [
    "AltitudeStep",
    "Circle",
    "Excite",
    "GoTo",
    "Hover",
    "Landing",
    "Path",
    "Rectangle",
    "Setpoint",
    "Takeoff",
    "Trajectory",
    "TrajectoryError",
    "Waypoints",
]
