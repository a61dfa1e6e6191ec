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
                                       # waypoints, excite (axis, signal
                                       # steps|doublet|chirp, amplitude [m/s], period [s],
                                       # duration [s])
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
    waypoints      points speed [corner_radius laps accel yaw_deg]: points [[x, y], ...]
                   flown at the segment's height, corners rounded to corner_radius [m]
and on every segment [name checks].

`load_mission(path)` returns a `Mission` or raises `MissionError`, whose one-line message
names the file, the line and the key (e.g. "missions/x.toml:14: segment 2 (rectangle):
speed: must be a positive number of m/s up to 30, not -1"). Unknown keys are refused with the
nearest known one suggested. Used by `groundstation check` and `fly`, and the UI.

This module reads the file and its top-level keys and tables; each segment is
`groundstation.mission.segments`'s, the errors' wording and lines
`groundstation.mission.errors`'s (`MissionError`, `TomlLines` and `SegmentSpec` are
importable from here too).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from common.param_schema import ParamError, from_table, read_text
from groundstation.flight.fence import Geofence
from groundstation.mission.errors import MissionError, TomlLines, fail, key_named, unknown_key
from groundstation.mission.segments import SegmentSpec, parse_segment
from groundstation.mission.settings import LinkSettings, Safety, VehicleSettings
from groundstation.trajectories import Path, TrajectoryError
from groundstation.trajectories.base import MAX_DURATION, MIN_HEIGHT

__all__ = ["Mission", "MissionError", "SegmentSpec", "TomlLines", "load_mission", "parse_mission"]

MAX_NAME = 64
"""[characters] A mission's name: it names the flight's log directory (a file name)."""
TOP_KEYS = ("name", "description", "height", "vehicle", "link", "safety", "params", "segment")
PARAM_NAME = re.compile(r"[A-Z0-9_]{1,16}")
"""A MAVLink parameter id: up to 16 characters (PX4's are upper case)."""
FLOAT32_MAX = 3.4028234663852886e38
INT32_MAX = 2**31 - 1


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
        raise fail(source, int(line.group(1)) if line else 0, "not valid TOML", str(exc)) from None
    lines = TomlLines(text)
    name, description, height = _header(data, source, lines)
    tables = _tables(data, height, source, lines)
    raw_segments = data.get("segment")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise fail(source, 0, "segment", "a mission needs at least one [[segment]]")
    segments = []
    position = (0.0, 0.0, float(height))
    for i, raw in enumerate(raw_segments):
        seg = parse_segment(raw, i, position, source, lines)
        segments.append(seg)
        position = tuple(seg.trajectory.sample(seg.trajectory.duration).pos.tolist())
    try:
        path = Path(tuple((s.name, s.trajectory) for s in segments))
    except TrajectoryError as exc:
        raise fail(source, 0, "segments", str(exc)) from None
    if path.duration > MAX_DURATION:
        raise fail(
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
            raise fail(
                source,
                lines.find(table, None if table else key),
                "mission",
                unknown_key(key, TOP_KEYS),
            )
    name = data.get("name", FilePath(source).stem[:MAX_NAME])
    description = data.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            raise fail(source, lines.find(None, key), key, "must be text")
    if not 0 < len(name) <= MAX_NAME:  # it names the flight's log directory
        raise fail(source, lines.find(None, "name"), "name", f"must be 1 to {MAX_NAME} characters")
    height = data.get("height", 3.0)
    if (
        isinstance(height, bool)
        or not isinstance(height, int | float)
        or not math.isfinite(height)
        or not 0.5 <= height <= 100
    ):
        raise fail(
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
            raise fail(source, lines.find(None, cls.SECTION), cls.SECTION, "must be a table")
        try:
            tables[cls.SECTION] = from_table(cls, raw, f"[{cls.SECTION}]")
        except ParamError as exc:
            at = lines.find(cls.SECTION, key_named(exc))
            raise MissionError(f"{source}:{at}: {exc}") from None
    if tables["safety"].geofence_height < height:
        raise fail(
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
        raise fail(source, lines.find(None, "params"), "params", "must be a table")
    out = {}
    for name, value in raw.items():
        at, where = lines.find("params", name), f"params.{name}"
        if not PARAM_NAME.fullmatch(name):
            raise fail(source, at, where, "is not a parameter name (1-16 of A-Z, 0-9, _)")
        if name == "MIS_TAKEOFF_ALT":
            raise fail(source, at, where, "is set by the mission's height")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail(source, at, where, f"must be a number, not {value!r}")
        limit = INT32_MAX if isinstance(value, int) else FLOAT32_MAX
        if not (isinstance(value, int) or math.isfinite(value)) or abs(value) > limit:
            raise fail(source, at, where, f"is out of range (a number within +-{limit:g})")
        out[name] = float(value)
    return out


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
            raise fail(
                source, 0, f"segment {seg}", f"leaves the geofence at t = {t:.1f} s: {breach}"
            )
        lowest = min(lowest, (float(sp.pos[2]), t, seg))
        if math.hypot(sp.vel[0], sp.vel[1]) > safety.max_speed:
            raise fail(
                source,
                0,
                f"segment {seg}",
                f"asks for more than max_speed ({safety.max_speed:g} m/s)",
            )
    z, t, seg = lowest
    if z < MIN_HEIGHT - 1e-9:
        raise fail(
            source,
            0,
            f"segment {seg}",
            f"goes down to {z:.2f} m at t = {t:.1f} s, below the {MIN_HEIGHT:g} m minimum",
        )
