"""The rectangle of the paper's Fig. 10: laps around a `length` x `width` rectangle.

It starts where the previous segment ended: the first side runs `length` metres along the
heading `heading_deg` (0: east), the second `width` metres to its left (counter-clockwise)
or right (clockwise). Corners are either stops (each side a rest-to-rest ramp, the vehicle
halts at every corner) or rounds (quarter circles of `corner_radius`, flown at constant
speed; then the rectangle's first corner lies `corner_radius` behind the start, so the
vehicle starts on the first side, just after it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector
from common.motion import LineMove
from groundstation.trajectories.base import (
    MAX_ACCEL,
    MAX_ANGLE,
    MAX_DISTANCE,
    MAX_SPEED,
    Setpoint,
    TrajectoryError,
    finite,
    one_of,
    positive,
    round_corner,
    vec3,
    whole_laps,
)
from groundstation.trajectories.curves import Arc, Curve, Line
from groundstation.trajectories.simple import DEFAULT_ACCEL

__all__ = ["Rectangle"]


@dataclass(frozen=True)
class Rectangle:
    """`laps` times around a rectangle from `start`."""

    start: Vector
    length: float
    width: float
    speed: float
    laps: int = 1
    corners: str = "stop"
    corner_radius: float = 0.5
    direction: str = "ccw"
    heading_deg: float = 0.0
    accel: float = DEFAULT_ACCEL
    yaw: float = 0.0
    _parts: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = vec3(self.start, "start")
        object.__setattr__(self, "start", p)
        length = positive(self.length, "length", "m", MAX_DISTANCE)
        width = positive(self.width, "width", "m", MAX_DISTANCE)
        speed = positive(self.speed, "speed", "m/s", MAX_SPEED)
        accel = positive(self.accel, "accel", "m/s^2", MAX_ACCEL)
        laps = whole_laps(self.laps)
        one_of(self.direction, "direction", ("ccw", "cw"))
        h = math.radians(finite(self.heading_deg, "heading_deg", MAX_ANGLE))
        yaw = finite(self.yaw, "yaw", math.tau)
        u = np.array([math.cos(h), math.sin(h)])
        turn = 1.0 if self.direction == "ccw" else -1.0
        v = turn * np.array([-u[1], u[0]])
        r = positive(self.corner_radius, "corner_radius", "m", MAX_DISTANCE)
        one_of(self.corners, "corners", ("stop", "round"))
        c0 = p[:2] - (r * u if self.corners == "round" else 0.0)
        corners = [c0, c0 + length * u, c0 + length * u + width * v, c0 + width * v]
        if self.corners == "stop":
            parts: list[LineMove | Curve] = []
            for _ in range(laps):
                for i in range(4):
                    a, b = corners[i], corners[(i + 1) % 4]
                    parts.append(LineMove([a[0], a[1], p[2]], [b[0], b[1], p[2]], speed, accel))
        else:
            if 2 * r > min(length, width):
                raise TrajectoryError(
                    "corner_radius", f"{r:g} m does not fit a {length:g} x {width:g} m rectangle"
                )
            round_corner(speed, r)
            dirs = [u, v, -u, -v]
            pieces: list[Line | Arc] = []
            for _ in range(laps):
                for i in range(4):
                    d, n = dirs[i], dirs[(i + 1) % 4]
                    a = corners[i] + r * d
                    b = corners[(i + 1) % 4] - r * d
                    pieces.append(Line(tuple(a), tuple(b)))
                    centre = b + r * n
                    start = math.atan2(-n[1], -n[0])
                    pieces.append(Arc(tuple(centre), r, start, turn * math.pi / 2))
            parts = [Curve(pieces, float(p[2]), speed, accel, yaw)]
        object.__setattr__(self, "_parts", tuple(parts))

    @property
    def duration(self) -> float:
        """[s]"""
        return sum(part.duration for part in self._parts)

    def sample(self, t: float) -> Setpoint:
        """On the rectangle."""
        for part in self._parts:
            if t < part.duration or part is self._parts[-1]:
                if isinstance(part, LineMove):
                    s = part.sample(t)
                    return Setpoint(s.pos, s.vel, s.acc, self.yaw)
                return part.sample(t)
            t -= part.duration
        raise AssertionError("unreachable")
