"""A mission file's `[[segment]]` tables: the keys each type takes (`SEGMENT_KEYS`,
`REQUIRED`), their checks, and the trajectory each becomes (`SegmentSpec`).

`parse_segment` reads one segment, starting where the one before it ended, and raises a
`MissionError` naming the file, the line and the key for anything wrong in it.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from common.param_schema import ParamError, from_table
from groundstation.mission.checks import MOVE_CHECKS, Checks
from groundstation.mission.errors import MissionError, TomlLines, fail, key_named, unknown_key
from groundstation.trajectories import (
    AltitudeStep,
    Circle,
    Excite,
    GoTo,
    Hover,
    Rectangle,
    Trajectory,
    TrajectoryError,
    Waypoints,
)
from groundstation.trajectories.base import MAX_ANGLE

__all__ = ["COMMON_KEYS", "REQUIRED", "SEGMENT_KEYS", "SegmentSpec", "parse_segment"]

SEGMENT_KEYS = {
    "hover": ("duration", "yaw_deg"),
    "goto": ("to", "speed", "accel", "hold", "yaw_deg"),
    "altitude_step": ("height", "duration", "yaw_deg"),
    "rectangle": (
        "length",
        "width",
        "speed",
        "laps",
        "corners",
        "corner_radius",
        "direction",
        "heading_deg",
        "accel",
        "yaw_deg",
    ),
    "circle": (
        "radius",
        "speed",
        "period",
        "laps",
        "direction",
        "start_angle_deg",
        "accel",
        "yaw_deg",
    ),
}
SEGMENT_KEYS["excite"] = ("axis", "signal", "amplitude", "period", "duration", "yaw_deg")
SEGMENT_KEYS["waypoints"] = ("points", "speed", "corner_radius", "laps", "accel", "yaw_deg")
REQUIRED = {
    "excite": ("axis", "signal", "amplitude", "period", "duration"),
    "hover": ("duration",),
    "goto": ("to", "speed"),
    "altitude_step": ("height", "duration"),
    "rectangle": ("length", "width", "speed"),
    "circle": ("radius",),
    "waypoints": ("points", "speed"),
}
COMMON_KEYS = ("type", "name", "checks")


@dataclass(frozen=True)
class SegmentSpec:
    """One segment as written, and its trajectory."""

    index: int
    kind: str
    name: str
    trajectory: Trajectory
    checks: Checks
    line: int


def parse_segment(
    raw: Any, i: int, start: tuple[float, float, float], source: str, lines: TomlLines
) -> SegmentSpec:
    """Segment `i` (0-based) of file `source`, its trajectory starting at `start`."""
    line = lines.find("segment", None, i)
    kind = _kind_of(raw, i, source, lines)
    where = f"segment {i + 1} ({kind})"
    name = raw.get("name", f"{i + 1}:{kind}")
    if not isinstance(name, str):
        raise fail(source, lines.find("segment", "name", i), where, "name must be text")
    args = {k: v for k, v in raw.items() if k not in COMMON_KEYS}
    yaw_deg = args.pop("yaw_deg", 0.0)
    if (
        isinstance(yaw_deg, bool)
        or not isinstance(yaw_deg, int | float)
        or not abs(yaw_deg) <= MAX_ANGLE
    ):
        raise fail(
            source,
            lines.find("segment", "yaw_deg", i),
            where,
            f"yaw_deg must be a number from {-MAX_ANGLE:g} to {MAX_ANGLE:g}, not {yaw_deg!r}",
        )
    try:
        trajectory = _build(kind, args, start, math.radians(yaw_deg))
    except TrajectoryError as exc:
        key = exc.field if exc.field in raw else ("to" if exc.field == "end" else exc.field)
        raise fail(source, lines.find("segment", key, i), f"{where}: {key}", exc.reason) from None
    except TypeError as exc:
        raise fail(source, line, where, f"bad value ({exc})") from None
    checks = _checks_of(raw, kind, trajectory, i, source, lines)
    return SegmentSpec(i, kind, name, trajectory, checks, line)


def _kind_of(raw: Any, i: int, source: str, lines: TomlLines) -> str:
    """A segment's type, once its keys are known, complete and consistent."""
    where = f"segment {i + 1}"
    line = lines.find("segment", None, i)
    if not isinstance(raw, dict):
        raise fail(source, line, where, "must be a table ([[segment]])")
    kind = raw.get("type")
    if not isinstance(kind, str) or kind not in SEGMENT_KEYS:
        near = difflib.get_close_matches(str(kind), list(SEGMENT_KEYS), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise fail(
            source,
            lines.find("segment", "type", i),
            f"{where}: type",
            f"{kind!r} is not one of {', '.join(SEGMENT_KEYS)}{hint}",
        )
    where = f"segment {i + 1} ({kind})"
    allowed = SEGMENT_KEYS[kind] + COMMON_KEYS
    for key in raw:
        if key not in allowed:
            raise fail(source, lines.find("segment", key, i), where, unknown_key(key, allowed))
    for key in REQUIRED[kind]:
        if key not in raw:
            raise fail(source, line, where, f"missing '{key}'")
    if kind == "circle" and ("speed" in raw) == ("period" in raw):
        raise fail(source, line, where, "give either 'speed' or 'period'")
    return kind


def _checks_of(
    raw: dict[str, Any], kind: str, trajectory: Trajectory, i: int, source: str, lines: TomlLines
) -> Checks:
    """A segment's [segment.checks], each of them possible on this kind of segment."""
    where = f"segment {i + 1} ({kind})"
    checks_raw = raw.get("checks", {})
    if not isinstance(checks_raw, dict):
        raise fail(
            source,
            lines.find("segment", "checks", i),
            where,
            "checks must be a table ([segment.checks])",
        )
    try:
        checks: Checks = from_table(Checks, checks_raw, f"{where}: [checks]")
    except ParamError as exc:
        line = lines.find("segment.checks", key_named(exc), i)
        raise MissionError(f"{source}:{line}: {exc}") from None
    for check in MOVE_CHECKS:
        if getattr(checks, check) is not None and kind not in ("goto", "altitude_step"):
            raise fail(
                source,
                lines.find("segment.checks", check, i),
                f"{where}: checks",
                f"{check} needs a move to a target (goto or altitude_step)",
            )
    if checks.steady_error is not None and checks.settle > trajectory.duration:
        raise fail(
            source,
            lines.find("segment.checks", "settle", i),
            f"{where}: checks",
            f"settle ({checks.settle:g} s) is longer than the segment "
            f"({trajectory.duration:.1f} s)",
        )
    return checks


def _build(kind: str, args: dict, start: tuple[float, float, float], yaw: float) -> Trajectory:
    for key, value in args.items():
        if isinstance(value, bool) or (
            key not in ("to", "points", "corners", "direction", "axis", "signal")
            and not isinstance(value, int | float)
        ):
            raise TrajectoryError(key, f"must be a number, not {value!r}")
    if kind == "hover":
        return Hover(start, args["duration"], yaw)
    if kind == "goto":
        return GoTo(
            start, args["to"], args["speed"], args.get("accel", 1.0), args.get("hold", 0.0), yaw
        )
    if kind == "altitude_step":
        return AltitudeStep(start, args["height"], args["duration"], yaw)
    if kind == "excite":
        return Excite(
            start,
            args["axis"],
            args["signal"],
            args["amplitude"],
            args["period"],
            args["duration"],
            yaw,
        )
    laps = args.get("laps", 1)
    if kind in ("rectangle", "waypoints") and isinstance(laps, float) and laps.is_integer():
        laps = int(laps)  # whole laps only: 2.0 is 2
    if kind == "waypoints":
        return Waypoints(
            start,
            args["points"],
            args["speed"],
            args.get("corner_radius", 0.5),
            laps,
            args.get("accel", 1.0),
            yaw,
        )
    if kind == "rectangle":
        return Rectangle(
            start,
            args["length"],
            args["width"],
            args["speed"],
            laps,
            args.get("corners", "stop"),
            args.get("corner_radius", 0.5),
            args.get("direction", "ccw"),
            args.get("heading_deg", 0.0),
            args.get("accel", 1.0),
            yaw,
        )
    return Circle(
        start,
        args["radius"],
        args.get("laps", 1.0),
        args.get("speed"),
        args.get("period"),
        args.get("direction", "ccw"),
        args.get("start_angle_deg", 0.0),
        args.get("accel", 1.0),
        yaw,
    )
