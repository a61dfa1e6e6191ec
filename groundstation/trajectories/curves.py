"""Plane curves flown at constant speed: straight pieces and circular arcs, with a speed
profile that starts and ends at rest (rectangles with round corners, circles).

A `Curve` is a list of pieces in the x-y plane at a fixed height; its arc length s runs
from 0 to `length`. `s(t)` follows a trapezoidal profile (`common.motion.LineMove` in one
dimension): position and velocity are continuous everywhere; the acceleration is the
profile's along the curve plus v^2 / r towards the centre on arcs.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from common.motion import LineMove, trapezoid
from groundstation.trajectories.base import Setpoint

__all__ = ["Arc", "Curve", "Line"]


@dataclass(frozen=True)
class Line:
    """From `a` to `b` (x-y)."""

    a: tuple[float, float]
    b: tuple[float, float]

    @property
    def length(self) -> float:
        """[m]"""
        return math.dist(self.a, self.b)

    def at(self, s: float) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(point, unit tangent, curvature) at arc length s along the piece."""
        (ax, ay), (bx, by) = self.a, self.b
        length = self.length
        tx, ty = (bx - ax) / length, (by - ay) / length
        return (ax + tx * s, ay + ty * s), (tx, ty), 0.0


@dataclass(frozen=True)
class Arc:
    """Around `centre` with `radius`, from angle `start` [rad], sweeping `sweep` (positive:
    counter-clockwise)."""

    centre: tuple[float, float]
    radius: float
    start: float
    sweep: float

    @property
    def length(self) -> float:
        """[m]"""
        return abs(self.sweep) * self.radius

    def at(self, s: float) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(point, unit tangent, signed curvature) at arc length s."""
        turn = 1.0 if self.sweep > 0 else -1.0
        ang = self.start + turn * s / self.radius
        c, sn = math.cos(ang), math.sin(ang)
        cx, cy = self.centre
        return (
            (cx + self.radius * c, cy + self.radius * sn),
            (-turn * sn, turn * c),
            turn / self.radius,
        )


class Curve:
    """Pieces flown one after the other at `speed`, starting and ending at rest."""

    def __init__(
        self, pieces: list[Line | Arc], height: float, speed: float, accel: float, yaw: float
    ) -> None:
        self.pieces = [p for p in pieces if p.length > 1e-12]
        self.height = height
        self.yaw = yaw
        self.speed, self.accel = speed, accel
        self.ends = [float(e) for e in np.cumsum([p.length for p in self.pieces])]
        self.length = self.ends[-1]
        self._duration = LineMove([0.0], [self.length], speed, accel).duration

    @property
    def duration(self) -> float:
        """[s]"""
        return self._duration

    def sample(self, t: float) -> Setpoint:
        """Position, velocity and acceleration at time t."""
        s, v, a = trapezoid(t, self.length, self.speed, self.accel)
        i = min(bisect.bisect_right(self.ends, s), len(self.pieces) - 1)
        start = self.ends[i - 1] if i > 0 else 0.0
        piece = self.pieces[i]
        (px, py), (tx, ty), curvature = piece.at(min(s - start, piece.length))
        centripetal = v * v * curvature  # along the normal (-ty, tx)
        return Setpoint(
            np.array([px, py, self.height]),
            np.array([tx * v, ty * v, 0.0]),
            np.array([tx * a - ty * centripetal, ty * a + tx * centripetal, 0.0]),
            self.yaw,
        )
