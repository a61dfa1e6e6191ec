"""Plane curves flown at constant speed: straight pieces and circular arcs, with a speed
profile that starts and ends at rest (rectangles with round corners, circles).

A `Curve` is a list of pieces in the x-y plane at a fixed height; its arc length s runs
from 0 to `length`. `s(t)` follows a trapezoidal profile (`sim.motion.LineMove` in one
dimension): position and velocity are continuous everywhere; the acceleration is the
profile's along the curve plus v^2 / r towards the centre on arcs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.trajectories.base import Setpoint
from sim.motion import LineMove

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

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(point, unit tangent, curvature) at arc length s along the piece."""
        a, b = np.array(self.a), np.array(self.b)
        t = (b - a) / self.length
        return a + t * s, t, 0.0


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

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(point, unit tangent, signed curvature) at arc length s."""
        turn = 1.0 if self.sweep > 0 else -1.0
        ang = self.start + turn * s / self.radius
        radial = np.array([math.cos(ang), math.sin(ang)])
        tangent = turn * np.array([-radial[1], radial[0]])
        return np.array(self.centre) + self.radius * radial, tangent, turn / self.radius


class Curve:
    """Pieces flown one after the other at `speed`, starting and ending at rest."""

    def __init__(self, pieces: list[Line | Arc], height: float, speed: float,
                 accel: float, yaw: float) -> None:
        self.pieces = [p for p in pieces if p.length > 1e-12]
        self.height = height
        self.yaw = yaw
        self.ends = np.cumsum([p.length for p in self.pieces])
        self.length = float(self.ends[-1])
        self._profile = LineMove([0.0], [self.length], speed, accel)

    @property
    def duration(self) -> float:
        """[s]"""
        return self._profile.duration

    def sample(self, t: float) -> Setpoint:
        """Position, velocity and acceleration at time t."""
        p = self._profile.sample(t)
        s, v, a = float(p.pos[0]), float(p.vel[0]), float(p.acc[0])
        i = min(int(np.searchsorted(self.ends, s, side="right")), len(self.pieces) - 1)
        start = self.ends[i - 1] if i > 0 else 0.0
        point, tangent, curvature = self.pieces[i].at(min(s - start, self.pieces[i].length))
        normal = np.array([-tangent[1], tangent[0]])
        acc = tangent * a + normal * (v * v * curvature)
        return Setpoint(np.array([point[0], point[1], self.height]),
                        np.array([tangent[0] * v, tangent[1] * v, 0.0]),
                        np.array([acc[0], acc[1], 0.0]), self.yaw)
