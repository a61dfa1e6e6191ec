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

# What a vehicle can fly bounds every number a trajectory is given, so that a typo such as
# 1e300 is refused when the trajectory is built, not met as a hang or an overflow later.
MAX_DURATION = 3600.0
"""[s] A segment, a period or a whole flight: longer than any multirotor battery lasts."""
MAX_DISTANCE = 10_000.0
"""[m] A coordinate, a length or a radius: the largest geofence radius a mission may set."""
MAX_SPEED = 30.0
"""[m/s] The largest `max_speed` a mission may set."""
MAX_ACCEL = 20.0
"""[m/s^2] About 2 g."""
MIN_HEIGHT = 0.5
"""[m] No trajectory, from the console or a mission file, goes lower (landing is its own
action)."""
MAX_TURN_ACCEL = 0.5 * 9.81
"""[m/s^2] The centripetal acceleration a curve may ask of the vehicle: half of g (a tilt of
about 27 degrees, with margin to the tilt limit for wind and the speed loop)."""
MAX_LAPS = 1000
MAX_ANGLE = 360.0
"""[deg] An angle is written within one turn either way."""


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
    """A 3-vector within `MAX_DISTANCE` of home, or TrajectoryError naming `field`."""
    if isinstance(value, list | tuple) and any(isinstance(x, bool) for x in value):
        raise TrajectoryError(field, f"must be three numbers, not {value!r}")  # True is 1
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TrajectoryError(field, f"must be three numbers, not {value!r}") from None
    if v.shape != (3,):
        raise TrajectoryError(field, f"must be three numbers [x, y, z], not {value!r}")
    if not np.all(np.isfinite(v)):
        raise TrajectoryError(field, "must be finite")
    if np.any(np.abs(v) > MAX_DISTANCE):
        raise TrajectoryError(field, f"must be within {MAX_DISTANCE:g} m of home, not {value!r}")
    return v


def positive(value: float, field: str, unit: str, most: float) -> float:
    """A number > 0 and <= `most`, or TrajectoryError."""
    if (
        not isinstance(value, int | float)
        or isinstance(value, bool)
        or not math.isfinite(value)
        or not 0 < value <= most
    ):
        raise TrajectoryError(
            field, f"must be a positive number of {unit} up to {most:g}, not {value!r}"
        )
    return float(value)


def finite(value: float, field: str, most: float) -> float:
    """A number within +-`most`, or TrajectoryError."""
    if (
        not isinstance(value, int | float)
        or isinstance(value, bool)
        or not math.isfinite(value)
        or abs(value) > most
    ):
        raise TrajectoryError(field, f"must be a number from {-most:g} to {most:g}, not {value!r}")
    return float(value)


def whole_laps(value: object) -> int:
    """A whole number of laps from 1 to `MAX_LAPS`, or TrajectoryError."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_LAPS:
        raise TrajectoryError(
            "laps", f"must be a whole number of laps from 1 to {MAX_LAPS}, not {value!r}"
        )
    return value


def round_corner(speed: float, radius: float) -> None:
    """TrajectoryError unless `speed` [m/s] round a corner of `radius` [m] stays within
    `MAX_TURN_ACCEL`."""
    if speed * speed / radius > MAX_TURN_ACCEL:
        raise TrajectoryError(
            "speed",
            f"{speed:g} m/s round a {radius:g} m corner needs {speed * speed / radius:.1f} "
            f"m/s^2, more than the vehicle's {MAX_TURN_ACCEL:.1f}",
        )


def one_of(value: object, field: str, options: tuple[str, ...]) -> str:
    """One of `options`, or TrajectoryError."""
    if value not in options:
        raise TrajectoryError(field, f"must be {' or '.join(map(repr, options))}, not {value!r}")
    return str(value)


def at_rest(pos: Vector, yaw: float) -> Setpoint:
    """A setpoint holding `pos` at heading `yaw`."""
    return Setpoint(np.array(pos, dtype=float), np.zeros(3), np.zeros(3), yaw)
