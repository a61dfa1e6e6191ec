"""A path through waypoints: straight legs from point to point, each corner rounded by an arc
of `corner_radius`, flown at constant speed with the velocity and acceleration feed-forward
of a `Curve` (rest to rest, centripetal acceleration on the arcs).

The path starts where the previous segment ended and flies at its height; `points` are
[x, y] metres from home. A path whose last point is its start can be flown `laps` times
without stopping: between laps its corner at the start is rounded as the others. What the
vehicle cannot fly is refused when the path is built: a leg too short for its corners'
arcs, a path that turns back on itself, a speed whose turns need more than
`base.MAX_TURN_ACCEL`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector
from groundstation.trajectories.base import (
    MAX_ACCEL,
    MAX_DISTANCE,
    MAX_SPEED,
    Setpoint,
    TrajectoryError,
    finite,
    positive,
    round_corner,
    vec3,
    whole_laps,
)
from groundstation.trajectories.curves import Arc, Curve, Line
from groundstation.trajectories.simple import DEFAULT_ACCEL

__all__ = ["MAX_POINTS", "Waypoints"]

MAX_POINTS = 10_000
"""Waypoints in one path at most (a path sampled from a curve at 1 cm over 100 m)."""
CLOSED = 1e-6
"""[m] A last point this close to the start closes the path."""
STRAIGHT = 1e-9
"""[rad] A turn smaller than this at a waypoint is no corner (the legs are in line)."""


def _points(value: object) -> list[np.ndarray]:
    """`points` as [x, y] arrays, or TrajectoryError naming the first bad one."""
    if not isinstance(value, list | tuple) or not value:
        raise TrajectoryError("points", "must be a list of [x, y] points, at least one")
    if len(value) > MAX_POINTS:
        raise TrajectoryError("points", f"{len(value)} points: at most {MAX_POINTS:,}")
    out = []
    for i, p in enumerate(value, 1):
        ok = isinstance(p, list | tuple) and len(p) == 2
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
        if not ok or not all(math.isfinite(x) and abs(x) <= MAX_DISTANCE for x in p):
            raise TrajectoryError(
                "points",
                f"point {i} must be two numbers [x, y] within {MAX_DISTANCE:g} m, not {p!r}",
            )
        out.append(np.array(p, dtype=float))
    return out


def _name(i: int, n: int) -> str:
    """Vertex i of the path (laps of n points after the start), as the file counts them."""
    return "the start" if i == 0 else f"point {(i - 1) % n + 1}"


@dataclass(frozen=True)
class Waypoints:
    """From `start` through `points` at `speed` [m/s], corners rounded to `corner_radius`."""

    start: Vector
    points: Sequence[Sequence[float]]
    speed: float
    corner_radius: float = 0.5
    laps: int = 1
    accel: float = DEFAULT_ACCEL
    yaw: float = 0.0
    _curve: Curve = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = vec3(self.start, "start")
        object.__setattr__(self, "start", p)
        points = _points(self.points)
        speed = positive(self.speed, "speed", "m/s", MAX_SPEED)
        accel = positive(self.accel, "accel", "m/s^2", MAX_ACCEL)
        r = positive(self.corner_radius, "corner_radius", "m", MAX_DISTANCE)
        yaw = finite(self.yaw, "yaw", math.tau)
        laps = whole_laps(self.laps)
        lap = [p[:2], *points]
        n = len(points)
        if laps > 1 and np.linalg.norm(lap[-1] - lap[0]) > CLOSED:
            raise TrajectoryError(
                "laps",
                f"a path flown more than once must end where it starts: its last point is "
                f"{lap[-1].tolist()}, the start {lap[0].tolist()}",
            )
        vertices = lap[:1] + lap[1:] * laps
        pieces, turns = self._pieces(vertices, r, n)
        if turns:
            round_corner(speed, r)
        object.__setattr__(self, "_curve", Curve(pieces, float(p[2]), speed, accel, yaw))

    @staticmethod
    def _pieces(vertices: list[np.ndarray], r: float, n: int) -> tuple[list[Line | Arc], bool]:
        """The legs between `vertices` and an arc at each inner one; whether any corner
        turns (n: legs a lap, for naming the points)."""
        legs = []
        for i in range(len(vertices) - 1):
            d = vertices[i + 1] - vertices[i]
            length = float(np.linalg.norm(d))
            if length <= CLOSED:
                raise TrajectoryError(
                    "points", f"{_name(i + 1, n)} is {_name(i, n)} again: a leg needs a length"
                )
            legs.append((d / length, length))
        cut = [0.0] * len(vertices)  # how far each corner's arc reaches along its legs
        arcs: list[Arc | None] = [None] * len(vertices)
        for i in range(1, len(vertices) - 1):
            (d1, _), (d2, _) = legs[i - 1], legs[i]
            turn = math.atan2(d1[0] * d2[1] - d1[1] * d2[0], float(d1 @ d2))
            if abs(turn) < STRAIGHT:
                continue
            if abs(turn) > math.pi - 1e-6:
                raise TrajectoryError(
                    "points", f"the path turns back on itself at {_name(i, n)}: no arc rounds it"
                )
            cut[i] = r * math.tan(abs(turn) / 2)
            entry = vertices[i] - cut[i] * d1
            normal = np.array([-d1[1], d1[0]]) * math.copysign(1.0, turn)  # towards the turn
            centre = entry + r * normal
            start = math.atan2(entry[1] - centre[1], entry[0] - centre[0])
            arcs[i] = Arc((float(centre[0]), float(centre[1])), r, start, turn)
        pieces: list[Line | Arc] = []
        for i, (d, length) in enumerate(legs):
            if cut[i] + cut[i + 1] > length + 1e-9:
                raise TrajectoryError(
                    "corner_radius",
                    f"{r:g} m does not fit between {_name(i, n)} and {_name(i + 1, n)}: "
                    f"{length:.2f} m apart, their corners need {cut[i] + cut[i + 1]:.2f} m",
                )
            a, b = vertices[i] + cut[i] * d, vertices[i + 1] - cut[i + 1] * d
            pieces.append(Line((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))))
            arc = arcs[i + 1]
            if arc is not None:
                pieces.append(arc)
        return pieces, any(a is not None for a in arcs)

    @property
    def duration(self) -> float:
        """[s]"""
        return self._curve.duration

    def sample(self, t: float) -> Setpoint:
        """On the path."""
        return self._curve.sample(t)
