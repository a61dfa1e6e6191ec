"""Hover, go-to (the paper's ramps, Fig. 7), altitude step (Fig. 6), take-off and landing.

Go-to, take-off and landing are straight lines with a trapezoidal speed profile
(`common.motion.LineMove`, shared with the vehicle's auto modes): position and velocity are
continuous, the acceleration is limited. The altitude step is the paper's: the height
reference jumps at the segment's start (the only discontinuity a trajectory may have).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector
from common.motion import LineMove
from groundstation.trajectories.base import (
    MAX_ACCEL,
    MAX_DISTANCE,
    MAX_DURATION,
    MAX_SPEED,
    MIN_HEIGHT,
    Setpoint,
    TrajectoryError,
    at_rest,
    finite,
    positive,
    vec3,
)

__all__ = ["AltitudeStep", "GoTo", "Hover", "Landing", "Takeoff"]

DEFAULT_ACCEL = 1.0
"""[m/s^2] Acceleration of go-to ramps unless a mission says otherwise."""


@dataclass(frozen=True)
class Hover:
    """Hold `position` for `duration` seconds."""

    position: Vector
    duration: float
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", vec3(self.position, "position"))
        positive(self.duration, "duration", "seconds", MAX_DURATION)
        finite(self.yaw, "yaw", math.tau)

    def sample(self, t: float) -> Setpoint:
        """Always the same point."""
        return at_rest(self.position, self.yaw)


@dataclass(frozen=True)
class GoTo:
    """A straight line from `start` to `end` at up to `speed`, rest to rest, then `hold`
    seconds at the end (the paper's position ramps)."""

    start: Vector
    end: Vector
    speed: float
    accel: float = DEFAULT_ACCEL
    hold: float = 0.0
    yaw: float = 0.0
    _move: LineMove = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a, b = vec3(self.start, "start"), vec3(self.end, "end")
        object.__setattr__(self, "start", a)
        object.__setattr__(self, "end", b)
        positive(self.speed, "speed", "m/s", MAX_SPEED)
        positive(self.accel, "accel", "m/s^2", MAX_ACCEL)
        finite(self.yaw, "yaw", math.tau)
        if not (math.isfinite(self.hold) and 0 <= self.hold <= MAX_DURATION):
            raise TrajectoryError(
                "hold", f"must be 0 to {MAX_DURATION:g} seconds, not {self.hold!r}"
            )
        if np.linalg.norm(b - a) == 0 and self.hold == 0:
            raise TrajectoryError("end", "is where the go-to starts: nothing to fly")
        object.__setattr__(self, "_move", LineMove(a, b, self.speed, self.accel))

    @property
    def duration(self) -> float:
        """Move time plus the hold [s]."""
        return self._move.duration + self.hold

    def sample(self, t: float) -> Setpoint:
        """On the line, with its velocity and acceleration."""
        s = self._move.sample(t)
        return Setpoint(s.pos, s.vel, s.acc, self.yaw)


@dataclass(frozen=True)
class AltitudeStep:
    """The height reference steps to `height` at `position`'s x-y, held `duration` s."""

    position: Vector  # x, y and the height before the step
    height: float
    duration: float
    yaw: float = 0.0

    def __post_init__(self) -> None:
        p = vec3(self.position, "position")
        object.__setattr__(self, "position", p)
        finite(self.height, "height", MAX_DISTANCE)
        positive(self.duration, "duration", "seconds", MAX_DURATION)
        if self.height == p[2]:
            raise TrajectoryError("height", "is the height already: no step")
        if self.height < MIN_HEIGHT:
            raise TrajectoryError(
                "height", f"{self.height:g} m is below the {MIN_HEIGHT:g} m minimum"
            )

    def sample(self, t: float) -> Setpoint:
        """The new height, at once."""
        return at_rest((self.position[0], self.position[1], self.height), self.yaw)


@dataclass(frozen=True)
class Takeoff(GoTo):
    """Straight up from a point on the ground to `end` (a go-to that must climb)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.end[2] > self.start[2] and np.allclose(self.end[:2], self.start[:2])):
            raise TrajectoryError("end", "a take-off climbs straight up")


@dataclass(frozen=True)
class Landing(GoTo):
    """Straight down to the ground (height 0) at `speed`."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.end[2] == 0.0 and np.allclose(self.end[:2], self.start[:2])):
            raise TrajectoryError("end", "a landing descends straight down to height 0")
