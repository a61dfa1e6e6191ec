"""The circle of the paper's Fig. 11: laps around a centre at constant speed.

The circle passes through its start point (where the previous segment ended): the centre is
`radius` away from it, in the direction `start_angle_deg + 180` (0: the centre lies west of
the start). It is flown counter-clockwise or clockwise, `laps` times, at `speed` (or one lap
per `period`), speeding up from rest and slowing down to rest at the start point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector
from groundstation.trajectories.base import (
    MAX_ACCEL,
    MAX_ANGLE,
    MAX_DISTANCE,
    MAX_DURATION,
    MAX_LAPS,
    MAX_SPEED,
    MAX_TURN_ACCEL,
    Setpoint,
    TrajectoryError,
    finite,
    one_of,
    positive,
    vec3,
)
from groundstation.trajectories.curves import Arc, Curve
from groundstation.trajectories.simple import DEFAULT_ACCEL

__all__ = ["Circle"]


@dataclass(frozen=True)
class Circle:
    """`laps` circles of `radius` through `start` at `speed` [m/s] (or `period` [s])."""

    start: Vector
    radius: float
    laps: float = 1.0
    speed: float | None = None
    period: float | None = None
    direction: str = "ccw"
    start_angle_deg: float = 0.0
    accel: float = DEFAULT_ACCEL
    yaw: float = 0.0
    _curve: Curve = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = vec3(self.start, "start")
        object.__setattr__(self, "start", p)
        r = positive(self.radius, "radius", "m", MAX_DISTANCE)
        positive(self.laps, "laps", "laps", MAX_LAPS)
        if (self.speed is None) == (self.period is None):
            raise TrajectoryError("speed", "give either speed or period, not both or neither")
        if self.speed is not None:
            speed = positive(self.speed, "speed", "m/s", MAX_SPEED)
        else:
            assert self.period is not None  # one of the two, checked above
            speed = 2 * math.pi * r / positive(self.period, "period", "seconds", MAX_DURATION)
        one_of(self.direction, "direction", ("ccw", "cw"))
        positive(self.accel, "accel", "m/s^2", MAX_ACCEL)
        if speed * speed / r > MAX_TURN_ACCEL:
            raise TrajectoryError(
                "speed",
                f"{speed:.2f} m/s on a {r:g} m circle needs "
                f"{speed * speed / r:.1f} m/s^2, more than the vehicle's {MAX_TURN_ACCEL:.1f}",
            )
        a0 = math.radians(finite(self.start_angle_deg, "start_angle_deg", MAX_ANGLE))
        centre = (p[0] - r * math.cos(a0), p[1] - r * math.sin(a0))
        sweep = 2 * math.pi * self.laps * (1.0 if self.direction == "ccw" else -1.0)
        object.__setattr__(
            self,
            "_curve",
            Curve(
                [Arc(centre, r, a0, sweep)],
                float(p[2]),
                speed,
                self.accel,
                finite(self.yaw, "yaw", math.tau),
            ),
        )

    @property
    def centre(self) -> np.ndarray:
        """Centre of the circle (x, y)."""
        arc = self._curve.pieces[0]
        assert isinstance(arc, Arc)  # a circle is one arc
        return np.array(arc.centre)

    @property
    def duration(self) -> float:
        """[s]"""
        return self._curve.duration

    def sample(self, t: float) -> Setpoint:
        """On the circle."""
        return self._curve.sample(t)
