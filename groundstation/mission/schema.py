"""Mission files (`missions/*.toml`): the format, and reading one strictly.

A mission is a flight and its regression test. The vehicle takes off to `height` above
home, flies the segments one after the other from (0, 0, height), then lands; each segment
may carry checks that the flight must pass. Coordinates are metres from home, world ENU:
x east, y north, z up (height).

    name = "rectangle"                 # shown in the UI and the logs
    description = "the 140 s rectangle of Fig. 10"
    height = 3.0                       # take-off height [m]

    [vehicle]                          # the simulated vehicle (ignored by a real one)
    seed = 1
    model = "full"                     # or "reduced" (eqs. 12 and 14)
    wind = true
    gps_noise = true

    [link]
    setpoint_rate = 50                 # [Hz], 1-200
    telemetry_rate = 50                # [Hz]
    rate_setpoints = false             # also ATTITUDE_TARGET (for identify --loop rate)

    [safety]                           # crossing one aborts: hold, then land
    geofence_radius = 50               # [m] from home
    geofence_height = 15               # [m] above home
    max_speed = 4                      # [m/s]
    min_battery = 0.3                  # charge needed to start
    abort_hold = 3                     # [s]

    [params]                           # vehicle parameters for this flight (MAVLink
    HB_POS_P = 0.8                     # names, set before take-off, read back, and put
    HB_POS_TI = 10000                  # back as they were when the flight ends)

    [[segment]]
    type = "hover"                     # hover, goto, altitude_step, rectangle, circle,
                                       # excite (axis, signal steps|doublet|chirp,
                                       # amplitude [m/s], period [s], duration [s])
    duration = 10

    [[segment]]
    type = "goto"
    to = [10, 0, 3]
    speed = 1.0
    hold = 15
    [segment.checks]                   # each optional; see `checks.Checks`
    steady_error = 0.5                 # [m]
    overshoot = 15                     # [%]
    delay = 3                          # [s]

Segment keys, by type (optional ones in brackets):
    hover          duration [yaw_deg]
    goto           to speed [accel hold yaw_deg]
    altitude_step  height duration [yaw_deg]
    rectangle      length width speed [laps corners corner_radius direction heading_deg
                   accel yaw_deg]
    circle         radius (speed | period) [laps direction start_angle_deg accel yaw_deg]
and on every segment [name checks].

`load_mission(path)` returns a `Mission` or raises `MissionError`, whose one-line message
names the file, the line and the key (e.g. "missions/x.toml:14: segment 2 (rectangle):
speed: must be a positive number of m/s up to 30, not -1"). Unknown keys are refused with the
nearest known one suggested. Used by `groundstation check` and `fly`, and the UI.

Why one module of 530 lines: the format's documentation (above) and its strict reader,
with an error for every way a file can be wrong, belong together.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from common.param_schema import ParamError, from_table, read_text
from groundstation.flight.fence import Geofence
from groundstation.mission.checks import MOVE_CHECKS, Checks
from groundstation.mission.settings import LinkSettings, Safety, VehicleSettings
from groundstation.trajectories import (
    AltitudeStep,
    Circle,
    Excite,
    GoTo,
    Hover,
    Path,
    Rectangle,
    Trajectory,
    TrajectoryError,
)
from groundstation.trajectories.base import MAX_ANGLE, MAX_DURATION, MIN_HEIGHT

__all__ = ["Mission", "MissionError", "SegmentSpec", "TomlLines", "load_mission", "parse_mission"]

MAX_NAME = 64
"""[characters] A mission's name: it names the flight's log directory (a file name)."""
TOP_KEYS = ("name", "description", "height", "vehicle", "link", "safety", "params", "segment")
PARAM_NAME = re.compile(r"[A-Z0-9_]{1,16}")
"""A MAVLink parameter id: up to 16 characters (PX4's are upper case)."""
FLOAT32_MAX = 3.4028234663852886e38
INT32_MAX = 2**31 - 1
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
REQUIRED = {
    "excite": ("axis", "signal", "amplitude", "period", "duration"),
    "hover": ("duration",),
    "goto": ("to", "speed"),
    "altitude_step": ("height", "duration"),
    "rectangle": ("length", "width", "speed"),
    "circle": ("radius",),
}
COMMON_KEYS = ("type", "name", "checks")


class MissionError(ValueError):
    """A mission file is invalid; the message names the file, line and key, in one line."""


@dataclass(frozen=True)
class SegmentSpec:
    """One segment as written, and the trajectory it became."""

    index: int
    kind: str
    name: str
    trajectory: Trajectory
    checks: Checks
    line: int


@dataclass(frozen=True)
class Mission:
    """A validated mission."""

    source: str
    name: str
    description: str
    height: float
    vehicle: VehicleSettings
    link: LinkSettings
    safety: Safety
    segments: tuple[SegmentSpec, ...]
    path: Path = field(repr=False)
    params: dict[str, float] = field(default_factory=dict)
    """Vehicle parameters (MAVLink name -> value) the flight sets first and restores after."""

    @property
    def duration(self) -> float:
        """Time the segments take [s] (take-off and landing not included)."""
        return self.path.duration


class TomlLines:
    """Finds the line of a table or key in the file text (tomllib gives no positions)."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()

    def _headers(self, name: str) -> list[int]:
        pattern = re.compile(rf"^\s*\[\[?\s*{re.escape(name)}\s*\]\]?\s*(#.*)?$")
        return [i for i, ln in enumerate(self.lines) if pattern.match(ln)]

    def _header(self, name: str, nth: int = 0) -> int:
        """0-based line of the nth `name` header; for `parent.sub`, of the `sub` table inside
        the nth [[parent]] (not every segment has its [segment.checks])."""
        parent, dot, _ = name.partition(".")
        starts = self._headers(parent if dot else name)
        if nth >= len(starts):
            return -1
        if not dot:
            return starts[nth]
        end = starts[nth + 1] if nth + 1 < len(starts) else len(self.lines)
        inside = [i for i in self._headers(name) if starts[nth] < i < end]
        return inside[0] if inside else -1

    def find(self, table: str | None, key: str | None, nth: int = 0) -> int:
        """1-based line of `key` in the nth `table` (None: top level); 0 if unknown."""
        start = self._header(table, nth) if table else -1
        if table and start < 0:
            return 0
        if key is None:
            return start + 1
        k = re.escape(key)
        key_re = re.compile(rf"""^\s*(?:{k}|"{k}"|'{k}')\s*=""")  # bare or quoted
        for i in range(start + 1, len(self.lines)):
            ln = self.lines[i]
            if re.match(r"^\s*\[", ln) and not (table and ln.strip().startswith(f"[{table}.")):
                break
            if key_re.match(ln):
                return i + 1
        return start + 1 if table else 0


def _fail(source: str, line: int, where: str, message: str) -> MissionError:
    loc = f"{source}:{line}" if line else source
    return MissionError(f"{loc}: {where}: {message}")


def _unknown(key: str, known: tuple[str, ...] | list[str]) -> str:
    near = difflib.get_close_matches(key, list(known), n=1)
    return f"unknown key '{key}'" + (f" (did you mean '{near[0]}'?)" if near else "")


def load_mission(path: str | FilePath) -> Mission:
    """Read and validate a mission file."""
    try:
        text = read_text(path, "mission file")
    except ParamError as exc:
        raise MissionError(str(exc)) from None
    return parse_mission(text, str(path))


def parse_mission(text: str, source: str = "<mission>") -> Mission:
    """Validate mission text; `source` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = re.search(r"line (\d+)", str(exc))
        raise _fail(source, int(line.group(1)) if line else 0, "not valid TOML", str(exc)) from None
    lines = TomlLines(text)
    name, description, height = _header(data, source, lines)
    tables = _tables(data, height, source, lines)
    raw_segments = data.get("segment")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise _fail(source, 0, "segment", "a mission needs at least one [[segment]]")
    segments = []
    position = (0.0, 0.0, float(height))
    for i, raw in enumerate(raw_segments):
        seg = _segment(raw, i, position, source, lines)
        segments.append(seg)
        position = tuple(seg.trajectory.sample(seg.trajectory.duration).pos.tolist())
    try:
        path = Path(tuple((s.name, s.trajectory) for s in segments))
    except TrajectoryError as exc:
        raise _fail(source, 0, "segments", str(exc)) from None
    if path.duration > MAX_DURATION:
        raise _fail(
            source,
            0,
            "segments",
            f"last {path.duration:.0f} s, more than a flight can ({MAX_DURATION:g} s)",
        )
    _check_fence(path, tables["safety"], source)
    params = _params(data.get("params", {}), source, lines)
    return Mission(
        source,
        name,
        description,
        float(height),
        tables["vehicle"],
        tables["link"],
        tables["safety"],
        tuple(segments),
        path,
        params,
    )


def _header(data: dict[str, Any], source: str, lines: TomlLines) -> tuple[str, str, float]:
    """The top-level keys: no unknown ones; name, description and take-off height."""
    for key, value in data.items():
        if key not in TOP_KEYS:
            table = key if isinstance(value, dict) else None
            raise _fail(
                source,
                lines.find(table, None if table else key),
                "mission",
                _unknown(key, TOP_KEYS),
            )
    name = data.get("name", FilePath(source).stem[:MAX_NAME])
    description = data.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise _fail(source, lines.find(None, key), key, "must be text")
    if not 0 < len(name) <= MAX_NAME:  # it names the flight's log directory
        raise _fail(source, lines.find(None, "name"), "name", f"must be 1 to {MAX_NAME} characters")
    height = data.get("height", 3.0)
    if (
        isinstance(height, bool)
        or not isinstance(height, int | float)
        or not math.isfinite(height)
        or not 0.5 <= height <= 100
    ):
        raise _fail(
            source,
            lines.find(None, "height"),
            "height",
            f"must be a take-off height of 0.5 to 100 m, not {height!r}",
        )
    return name, description, float(height)


def _tables(data: dict[str, Any], height: float, source: str, lines: TomlLines) -> dict[str, Any]:
    """The [vehicle], [link] and [safety] tables, by name."""
    tables = {}
    for cls in (VehicleSettings, LinkSettings, Safety):
        raw = data.get(cls.SECTION, {})
        if not isinstance(raw, dict):
            raise _fail(source, lines.find(None, cls.SECTION), cls.SECTION, "must be a table")
        try:
            tables[cls.SECTION] = from_table(cls, raw, f"[{cls.SECTION}]")
        except ParamError as exc:
            text = str(exc)
            found = re.search(r"(?:key '|\.)(\w+)", text)
            at = lines.find(cls.SECTION, found.group(1) if found else None)
            raise MissionError(f"{source}:{at}: {text}") from None
    if tables["safety"].geofence_height < height:
        raise _fail(
            source,
            lines.find("safety", "geofence_height"),
            "safety.geofence_height",
            f"{tables['safety'].geofence_height:g} m is below the take-off height",
        )
    return tables


def _params(raw: Any, source: str, lines: TomlLines) -> dict[str, float]:
    """The [params] table: MAVLink parameter names and numbers that fit the wire (the
    vehicle checks the names and its own ranges when they are set)."""
    if not isinstance(raw, dict):
        raise _fail(source, lines.find(None, "params"), "params", "must be a table")
    out = {}
    for name, value in raw.items():
        at, where = lines.find("params", name), f"params.{name}"
        if not PARAM_NAME.fullmatch(name):
            raise _fail(source, at, where, "is not a parameter name (1-16 of A-Z, 0-9, _)")
        if name == "MIS_TAKEOFF_ALT":
            raise _fail(source, at, where, "is set by the mission's height")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(source, at, where, f"must be a number, not {value!r}")
        limit = INT32_MAX if isinstance(value, int) else FLOAT32_MAX
        if not (isinstance(value, int) or math.isfinite(value)) or abs(value) > limit:
            raise _fail(source, at, where, f"is out of range (a number within +-{limit:g})")
        out[name] = float(value)
    return out


def _segment(
    raw: Any, i: int, start: tuple[float, float, float], source: str, lines: TomlLines
) -> SegmentSpec:
    line = lines.find("segment", None, i)
    kind = _kind_of(raw, i, source, lines)
    where = f"segment {i + 1} ({kind})"
    name = raw.get("name", f"{i + 1}:{kind}")
    if not isinstance(name, str):
        raise _fail(source, lines.find("segment", "name", i), where, "name must be text")
    args = {k: v for k, v in raw.items() if k not in COMMON_KEYS}
    yaw_deg = args.pop("yaw_deg", 0.0)
    if (
        isinstance(yaw_deg, bool)
        or not isinstance(yaw_deg, int | float)
        or not abs(yaw_deg) <= MAX_ANGLE
    ):
        raise _fail(
            source,
            lines.find("segment", "yaw_deg", i),
            where,
            f"yaw_deg must be a number from {-MAX_ANGLE:g} to {MAX_ANGLE:g}, not {yaw_deg!r}",
        )
    try:
        trajectory = _build(kind, args, start, math.radians(yaw_deg))
    except TrajectoryError as exc:
        key = exc.field if exc.field in raw else ("to" if exc.field == "end" else exc.field)
        raise _fail(source, lines.find("segment", key, i), f"{where}: {key}", exc.reason) from None
    except TypeError as exc:
        raise _fail(source, line, where, f"bad value ({exc})") from None
    checks = _checks_of(raw, kind, trajectory, i, source, lines)
    return SegmentSpec(i, kind, name, trajectory, checks, line)


def _kind_of(raw: Any, i: int, source: str, lines: TomlLines) -> str:
    """A segment's type, once its keys are known, complete and consistent."""
    where = f"segment {i + 1}"
    line = lines.find("segment", None, i)
    if not isinstance(raw, dict):
        raise _fail(source, line, where, "must be a table ([[segment]])")
    kind = raw.get("type")
    if not isinstance(kind, str) or kind not in SEGMENT_KEYS:
        near = difflib.get_close_matches(str(kind), list(SEGMENT_KEYS), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise _fail(
            source,
            lines.find("segment", "type", i),
            f"{where}: type",
            f"{kind!r} is not one of {', '.join(SEGMENT_KEYS)}{hint}",
        )
    where = f"segment {i + 1} ({kind})"
    allowed = SEGMENT_KEYS[kind] + COMMON_KEYS
    for key in raw:
        if key not in allowed:
            raise _fail(source, lines.find("segment", key, i), where, _unknown(key, allowed))
    for key in REQUIRED[kind]:
        if key not in raw:
            raise _fail(source, line, where, f"missing '{key}'")
    if kind == "circle" and ("speed" in raw) == ("period" in raw):
        raise _fail(source, line, where, "give either 'speed' or 'period'")
    return kind


def _checks_of(
    raw: dict[str, Any], kind: str, trajectory: Trajectory, i: int, source: str, lines: TomlLines
) -> Checks:
    """A segment's [segment.checks], each of them possible on this kind of segment."""
    where = f"segment {i + 1} ({kind})"
    checks_raw = raw.get("checks", {})
    if not isinstance(checks_raw, dict):
        raise _fail(
            source,
            lines.find("segment", "checks", i),
            where,
            "checks must be a table ([segment.checks])",
        )
    try:
        checks: Checks = from_table(Checks, checks_raw, f"{where}: [checks]")
    except ParamError as exc:
        key = re.search(r"(?:key '|\.)(\w+)", str(exc))
        line = lines.find("segment.checks", key.group(1) if key else None, i)
        raise MissionError(f"{source}:{line}: {exc}") from None
    for check in MOVE_CHECKS:
        if getattr(checks, check) is not None and kind not in ("goto", "altitude_step"):
            raise _fail(
                source,
                lines.find("segment.checks", check, i),
                f"{where}: checks",
                f"{check} needs a move to a target (goto or altitude_step)",
            )
    if checks.steady_error is not None and checks.settle > trajectory.duration:
        raise _fail(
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
            key not in ("to", "corners", "direction", "axis", "signal")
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
    if kind == "rectangle":
        laps = args.get("laps", 1)
        if isinstance(laps, float) and laps.is_integer():
            laps = int(laps)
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


def _check_fence(path: Path, safety: Safety, source: str) -> None:
    """Refuse a mission whose own path leaves its geofence, goes below the minimum height
    (the ground) or exceeds its speed limit."""
    fence = Geofence(safety.geofence_radius, safety.geofence_height)
    lowest = (math.inf, 0.0, "")
    n = max(100, int(path.duration * 10))
    for k in range(n + 1):
        t = path.duration * k / n
        sp = path.sample(t)
        seg = path.segments[path.segment_at(t)][0]
        breach = fence.breach(sp.pos)
        if breach is not None:
            raise _fail(
                source, 0, f"segment {seg}", f"leaves the geofence at t = {t:.1f} s: {breach}"
            )
        lowest = min(lowest, (float(sp.pos[2]), t, seg))
        if math.hypot(sp.vel[0], sp.vel[1]) > safety.max_speed:
            raise _fail(
                source,
                0,
                f"segment {seg}",
                f"asks for more than max_speed ({safety.max_speed:g} m/s)",
            )
    z, t, seg = lowest
    if z < MIN_HEIGHT - 1e-9:
        raise _fail(
            source,
            0,
            f"segment {seg}",
            f"goes down to {z:.2f} m at t = {t:.1f} s, below the {MIN_HEIGHT:g} m minimum",
        )
