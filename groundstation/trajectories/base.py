"""The contract every trajectory keeps: a pure function of time, validated when built.

A trajectory has a `duration` [s] and `sample(t)` giving the `Setpoint` at t seconds after
it begins (before 0: its start; after `duration`: its end, at rest unless it says
otherwise). Setpoints are world ENU (x east, y north, z up, metres from home), SI, with the
velocity and acceleration that the vehicle's loops use as feed-forward and the heading yaw
(counter-clockwise from east). No clock, no I/O: the streamer samples them, the mission
runner chains them (`path.Path`), tests check them with hypothesis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from common.frames import Vector

__all__ = ["Setpoint", "Trajectory", "TrajectoryError", "vec3"]


class TrajectoryError(ValueError):
    """A trajectory parameter is invalid: `field` names it, the message says why."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.reason = message

    def __reduce__(self) -> tuple:
        # crosses process boundaries whole (the console's operator runs in its own process)
        return (type(self), (self.field, self.reason))


@dataclass(frozen=True)
class Setpoint:
    """Where the vehicle should be at one instant (world ENU, SI)."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float
    yaw_rate: float = 0.0


@runtime_checkable
class Trajectory(Protocol):
    """A setpoint as a function of time."""

    @property
    def duration(self) -> float:
        """How long the trajectory lasts [s]."""

    def sample(self, t: float) -> Setpoint:
        """The setpoint `t` seconds after the trajectory begins."""


def vec3(value: Vector, field: str) -> np.ndarray:
    """A finite 3-vector, or TrajectoryError naming `field`."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(field, f"must be three numbers, not {value!r}") from None
    if v.shape != (3,):
        raise TrajectoryError(field, f"must be three numbers [x, y, z], not {value!r}")
    if not np.all(np.isfinite(v)):
        raise TrajectoryError(field, "must be finite")
    return v


def positive(value: float, field: str, unit: str) -> float:
    """A finite number > 0, or TrajectoryError."""
    if (
        not isinstance(value, int | float)
        or isinstance(value, bool)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise TrajectoryError(field, f"must be a positive number of {unit}, not {value!r}")
    return float(value)


def finite(value: float, field: str) -> float:
    """A finite number, or TrajectoryError."""
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        raise TrajectoryError(field, f"must be a finite number, not {value!r}")
    return float(value)


def one_of(value: object, field: str, options: tuple[str, ...]) -> str:
    """One of `options`, or TrajectoryError."""
    if value not in options:
        raise TrajectoryError(field, f"must be {' or '.join(map(repr, options))}, not {value!r}")
    return str(value)


def at_rest(pos: Vector, yaw: float) -> Setpoint:
    """A setpoint holding `pos` at heading `yaw`."""
    return Setpoint(np.array(pos, dtype=float), np.zeros(3), np.zeros(3), yaw)
