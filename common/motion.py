"""Straight-line moves with a trapezoidal speed profile: the building block of the auto
modes (take-off, landing, return, waypoints) and of the ground station's go-to ramps.

A move from `start` to `end` accelerates at `accel` up to `speed`, cruises, and brakes to a
stop at `end` (a triangle when the distance is too short to reach cruise). Position and
velocity are continuous; the acceleration is piecewise constant. Pure: `sample(t)` is a
function of the time since the move began. Frame-agnostic (the callers use world ENU).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector

__all__ = ["LineMove", "MoveSample", "trapezoid"]


def trapezoid(t: float, length: float, speed: float, accel: float) -> tuple[float, float, float]:
    """(distance, speed, acceleration) at time t of a rest-to-rest move over `length` that
    accelerates at `accel` up to `speed` (a triangle when too short to reach it)."""
    if length <= 0.0:
        return 0.0, 0.0, 0.0
    v = min(speed, math.sqrt(length * accel))
    t_acc = v / accel
    t_cruise = (length - v * t_acc) / v
    total = 2.0 * t_acc + t_cruise
    if t <= 0.0:
        return 0.0, 0.0, accel if t == 0.0 else 0.0
    if t >= total:
        return length, 0.0, 0.0
    if t < t_acc:
        return 0.5 * accel * t * t, accel * t, accel
    if t < t_acc + t_cruise:
        return 0.5 * v * t_acc + v * (t - t_acc), v, 0.0
    tb = total - t
    return length - 0.5 * accel * tb * tb, accel * tb, -accel


@dataclass(frozen=True)
class MoveSample:
    """Where a move is at one instant."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    done: bool


@dataclass(frozen=True)
class LineMove:
    """A rest-to-rest straight line from `start` to `end` [m] at up to `speed` [m/s]."""

    start: Vector
    end: Vector
    speed: float
    accel: float = 1.0
    _geometry: tuple[np.ndarray, np.ndarray, float, float, float, float] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise ValueError(f"speed must be positive and finite, not {self.speed!r}")
        if not (self.accel > 0 and math.isfinite(self.accel)):
            raise ValueError(f"acceleration must be positive and finite, not {self.accel!r}")
        a = np.asarray(self.start, dtype=float)
        b = np.asarray(self.end, dtype=float)
        if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError("start and end must be finite points of the same dimension")
        length = float(np.linalg.norm(b - a))
        direction = (b - a) / length if length > 0 else np.zeros_like(a)
        v = min(self.speed, math.sqrt(length * self.accel))  # triangle if too short
        t_acc = v / self.accel
        t_cruise = (length - v * t_acc) / v if v > 0 else 0.0
        object.__setattr__(self, "_geometry", (a, direction, length, v, t_acc, t_cruise))

    @property
    def duration(self) -> float:
        """Time from start to stop [s]."""
        _, _, _, _, t_acc, t_cruise = self._geometry
        return 2 * t_acc + t_cruise

    @property
    def length(self) -> float:
        """Distance covered [m]."""
        return self._geometry[2]

    def sample(self, t: float) -> MoveSample:
        """The move `t` seconds after it began (before 0: at the start; after: at the end)."""
        a, d, length, _, _, _ = self._geometry
        if length == 0.0 or t >= self.duration:
            return MoveSample(a + d * length, np.zeros_like(a), np.zeros_like(a), True)
        s, sv, sa = trapezoid(max(0.0, t), length, self.speed, self.accel)
        return MoveSample(a + d * s, d * sv, d * sa, False)
