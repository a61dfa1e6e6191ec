"""The trajectories an operator picks from the console: their fields (with defaults, units
and ranges) and how each is built from where the vehicle is.

A `Choice` is one menu entry; `Choice.build(values, start)` turns the form's text values
into a `Trajectory` starting at `start` (x, y, height from home), or raises
`TrajectoryError` naming the field that is wrong and why, so the form can show the reason
next to it. `plan` builds it once and checks its path before it is flown (the geofence,
the minimum height, the speed limit): the form plans as it is typed, with no round trip to
the operator, and hands the `Plan` to the operator to fly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from groundstation.flight.fence import Geofence
from groundstation.trajectories.base import MIN_HEIGHT, Trajectory, TrajectoryError
from groundstation.trajectories.circle import Circle
from groundstation.trajectories.rectangle import Rectangle
from groundstation.trajectories.simple import AltitudeStep, GoTo, Hover

__all__ = ["CATALOG", "Choice", "Field", "Plan", "check_path", "choice_of", "plan", "sample_path"]


@dataclass(frozen=True)
class Field:
    """One parameter of a trajectory, as the form shows it."""

    name: str
    label: str
    default: str
    unit: str = ""
    kind: str = "float"  # "float", "int" or "choice"
    options: tuple[str, ...] = ()

    def parse(self, text: str) -> float | int | str:
        """The typed value of the form's text, or TrajectoryError naming this field."""
        text = text.strip()
        if self.kind == "choice":
            if text not in self.options:
                raise TrajectoryError(self.name, f"must be one of {', '.join(self.options)}")
            return text
        try:
            value = int(text) if self.kind == "int" else float(text)
        except ValueError:
            what = "a whole number" if self.kind == "int" else "a number"
            raise TrajectoryError(self.name, f"must be {what}, not {text!r}") from None
        if not math.isfinite(value):
            raise TrajectoryError(self.name, f"must be finite, not {text!r}")
        return value


Builder = Callable[[Mapping[str, Any], tuple[float, float, float]], Trajectory]
"""Makes a trajectory from the form's values (each typed as its `Field` says) and a start."""


@dataclass(frozen=True)
class Choice:
    """A trajectory of the menu."""

    key: str
    title: str
    description: str
    fields: tuple[Field, ...]
    make: Builder

    def build(self, values: Mapping[str, str], start: tuple[float, float, float]) -> Trajectory:
        """The trajectory from the form's text `values`, starting at `start`."""
        typed = {f.name: f.parse(values.get(f.name, f.default)) for f in self.fields}
        return self.make(typed, start)


def _height(value: float, name: str = "height") -> float:
    if value < MIN_HEIGHT:
        raise TrajectoryError(name, f"{value:g} m is below the {MIN_HEIGHT:g} m minimum")
    return value


def _goto(v: Mapping, start: tuple[float, float, float]) -> Trajectory:
    end = (v["x"], v["y"], _height(v["height"]))
    return GoTo(start, end, v["speed"], hold=v["hold"])


def _rectangle(v: Mapping, start: tuple[float, float, float]) -> Trajectory:
    return Rectangle(
        start,
        v["length"],
        v["width"],
        v["speed"],
        laps=v["laps"],
        corners=v["corners"],
        corner_radius=v["corner_radius"],
        direction=v["direction"],
        heading_deg=v["heading"],
    )


def _circle(v: Mapping, start: tuple[float, float, float]) -> Trajectory:
    return Circle(
        start,
        v["radius"],
        laps=v["laps"],
        period=v["period"],
        direction=v["direction"],
        start_angle_deg=v["start_angle"],
    )


SPEED = Field("speed", "speed", "0.5", "m/s")
DIRECTION = Field("direction", "direction", "ccw", kind="choice", options=("ccw", "cw"))

CATALOG: tuple[Choice, ...] = (
    Choice(
        "hover",
        "hover",
        "hold where the vehicle is",
        (Field("duration", "duration", "30", "s"),),
        lambda v, s: Hover(s, v["duration"]),
    ),
    Choice(
        "goto",
        "go-to",
        "a straight ramp to a point (the paper's position ramps)",
        (
            Field("x", "x (east)", "2", "m"),
            Field("y", "y (north)", "0", "m"),
            Field("height", "height", "3", "m"),
            SPEED,
            Field("hold", "hold at end", "5", "s"),
        ),
        _goto,
    ),
    Choice(
        "step",
        "altitude step",
        "the height reference steps at once (the paper's Fig. 6)",
        (Field("height", "new height", "4", "m"), Field("duration", "hold", "20", "s")),
        lambda v, s: AltitudeStep(s, _height(v["height"]), v["duration"]),
    ),
    Choice(
        "rectangle",
        "rectangle",
        "laps of a rectangle from here (the paper's Fig. 10)",
        (
            Field("length", "length", "7", "m"),
            Field("width", "width", "5", "m"),
            SPEED,
            Field("laps", "laps", "1", kind="int"),
            Field("corners", "corners", "round", kind="choice", options=("round", "stop")),
            Field("corner_radius", "corner radius", "1", "m"),
            DIRECTION,
            Field("heading", "heading", "0", "deg"),
        ),
        _rectangle,
    ),
    Choice(
        "circle",
        "circle",
        "laps of a circle through here (the paper's Fig. 11)",
        (
            Field("radius", "radius", "3", "m"),
            Field("period", "period", "28", "s"),
            Field("laps", "laps", "1"),
            DIRECTION,
            Field("start_angle", "start angle", "0", "deg"),
        ),
        _circle,
    ),
)


def choice_of(key: str) -> Choice:
    """The menu entry `key`, or TrajectoryError."""
    for choice in CATALOG:
        if choice.key == key:
            return choice
    raise TrajectoryError(
        "type", f"no trajectory {key!r} (known: {', '.join(c.key for c in CATALOG)})"
    )


def sample_path(traj: Trajectory, points: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(positions n x 3, horizontal speeds n) of `points` samples along the trajectory,
    evenly in time."""
    samples = [traj.sample(float(t)) for t in np.linspace(0.0, max(traj.duration, 0.0), points)]
    pos = np.array([sp.pos for sp in samples])
    speeds = np.array([math.hypot(sp.vel[0], sp.vel[1]) for sp in samples])
    return pos, speeds


def check_path(path: np.ndarray, speeds: np.ndarray, fence: Geofence, max_speed: float) -> None:
    """TrajectoryError if a point of `path` (relative to home) leaves the geofence or goes
    below the minimum height, or its speed exceeds `max_speed` [m/s]."""
    breach = fence.first_breach(path)
    if breach is not None:
        raise TrajectoryError("path", f"leaves the geofence: {breach[1]}")
    low = float(np.min(path[:, 2]))
    if low < MIN_HEIGHT - 1e-9:
        raise TrajectoryError("path", f"goes down to {low:.1f} m, below {MIN_HEIGHT:g} m")
    fastest = float(np.max(speeds))
    if fastest > max_speed + 1e-9:
        raise TrajectoryError(
            "path", f"asks for {fastest:.1f} m/s, above the speed limit ({max_speed:g} m/s)"
        )


@dataclass(frozen=True)
class Plan:
    """A trajectory of the menu built from where it begins and checked: what the operator
    flies (a plain value: it crosses to the operator's process whole)."""

    key: str
    title: str
    trajectory: Trajectory
    start: tuple[float, float, float]
    """Where it begins, relative to home."""
    path: np.ndarray
    """Its positions relative to home (n x 3), for the preview and the plots."""
    fence: Geofence
    max_speed: float
    """The limits it was checked against [m/s]."""

    @property
    def duration(self) -> float:
        """How long it flies [s]."""
        return self.trajectory.duration


def plan(
    key: str,
    values: Mapping[str, str],
    start: tuple[float, float, float],
    fence: Geofence,
    max_speed: float,
) -> Plan:
    """The trajectory `key` of the menu from the form's text `values`, beginning at `start`
    (relative to home), its path checked (`check_path`); TrajectoryError names what is
    wrong."""
    choice = choice_of(key)
    traj = choice.build(values, start)
    path, speeds = sample_path(traj)
    check_path(path, speeds, fence, max_speed)
    return Plan(key, choice.title, traj, start, path, fence, max_speed)
