"""A flight cut into the segments it flew: from its mission, or from the setpoints alone.

With the mission (the flight's own `summary.json`, or `--mission FILE`), each segment is the
mission's, placed on the log's clock: by the path start and home the runner recorded, or, for
a log from another tool, by aligning the mission's path to the streamed setpoints (the time
shift and the offset that fit them best). Without one, the setpoints say what was flown:
where they hold still (`hold`), jump and hold (`step`), move in a straight line (`ramp`) or
follow a curve (`curve`), in each stretch flown in OFFBOARD.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from groundstation.analysis.flight_data import FlightData, LogError
from groundstation.mission.checks import Checks
from groundstation.mission.schema import Mission, MissionError, load_mission, parse_mission
from groundstation.trajectories import AltitudeStep, GoTo, Trajectory

__all__ = ["Placement", "Segment", "find_segments", "mission_of", "place_mission"]

STILL = 0.05
"""Setpoint speed [m/s] below which the reference holds still."""
JUMP = 0.5
"""A setpoint moving this far [m] between two samples is a step."""
STRAIGHT = 0.05
"""Turn rate [rad/s] of the setpoint's direction below which a move is a ramp."""
SHORTEST = 1.0
"""Seconds: shorter stretches join their neighbour."""


@dataclass(frozen=True)
class Segment:
    """A stretch of the flight on the log's clock; from a mission, its trajectory and checks."""

    name: str
    kind: str
    start: float
    end: float
    trajectory: Trajectory | None = None
    checks: Checks | None = None
    move: tuple[np.ndarray, np.ndarray] | None = None
    """(start, target) world ENU of a move to a point (a step, a go-to), for overshoot."""

    @property
    def duration(self) -> float:
        """Seconds."""
        return self.end - self.start


@dataclass(frozen=True)
class Placement:
    """Where a mission's path sits in a log: its start [s, log clock] and home (world ENU)."""

    t0: float
    home: np.ndarray
    how: str


def mission_of(data: FlightData, mission_file: Path | None) -> tuple[Mission, dict] | str | None:
    """The flight's mission: `mission_file`, else the summary.json beside the log (with the
    summary), else None; or why the summary's mission no longer reads (an older log, from
    before a rule the mission breaks: the log alone then, not an error)."""
    summary_path = data.path.with_name("summary.json")
    summary: dict = {}
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            summary = {}  # a summary half written by a killed process: the log alone
        if not isinstance(summary, dict):
            summary = {}  # not one of ours (a list, null): the log alone
    if mission_file is not None:
        try:
            return load_mission(mission_file), {}
        except MissionError as exc:
            raise LogError(str(exc)) from None
    text = summary.get("mission_text")
    if isinstance(text, str):
        try:
            return parse_mission(text, str(summary_path)), summary
        except MissionError as exc:
            return str(exc)
    return None


def place_mission(data: FlightData, mission: Mission, summary: dict) -> Placement:
    """Where the mission's path starts in the log, and its home."""
    start, home = summary.get("path_start_unix"), summary.get("home_enu")
    if (
        isinstance(start, int | float)
        and isinstance(home, list)
        and len(home) == 3
        and all(isinstance(x, int | float) and math.isfinite(x) for x in home)
    ):
        return Placement(float(start) - data.start_unix, np.array(home, float), "recorded")
    return _align(data, mission)


def _align(data: FlightData, mission: Mission) -> Placement:
    """The time shift (and the home it implies) that lays the path on the setpoints best:
    a coarse search at 0.1 s over the offboard stretches, then 5 ms around the best."""
    data.require("ref_pos")
    path = mission.path
    ref = data.ref_pos
    spans = data.offboard_spans() or [(float(ref.t[0]), float(ref.t[-1]))]
    lo = spans[0][0] - 2.0
    hi = max(lo, spans[-1][1] - path.duration + 2.0)
    probe = np.linspace(0.0, path.duration, 200)
    shape = np.array([path.sample(x).pos for x in probe])

    def cost(t0: float) -> tuple[float, np.ndarray]:
        sp = ref.at(probe + t0)
        ok = np.isfinite(sp).all(axis=1)
        if ok.sum() < 20:
            return math.inf, np.zeros(3)
        home = np.median(sp[ok] - shape[ok], axis=0)
        return float(np.mean(np.linalg.norm(sp[ok] - shape[ok] - home, axis=1))), home

    best = min(np.arange(lo, hi + 0.1, 0.1), key=lambda t0: cost(t0)[0])
    best = min(np.arange(best - 0.1, best + 0.1, 0.005), key=lambda t0: cost(t0)[0])
    err, home = cost(best)
    if not math.isfinite(err) or err > 0.5:
        raise LogError(
            f"{data.path}: the mission's path does not match the setpoints in the log "
            f"(best fit {err:.2f} m off): another mission?"
        )
    return Placement(float(best), home, f"aligned to the setpoints ({err * 100:.1f} cm)")


def _move(traj: Trajectory, home: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if isinstance(traj, GoTo):
        return np.asarray(traj.start) + home, np.asarray(traj.end) + home
    if isinstance(traj, AltitudeStep):
        p = np.asarray(traj.position)
        return p + home, np.array([p[0], p[1], traj.height]) + home
    return None


def mission_segments(mission: Mission, place: Placement) -> list[Segment]:
    """The mission's segments on the log's clock."""
    out = []
    t = place.t0
    for spec in mission.segments:
        traj = spec.trajectory
        out.append(
            Segment(
                spec.name,
                spec.kind,
                t,
                t + traj.duration,
                traj,
                spec.checks,
                _move(traj, place.home),
            )
        )
        t += traj.duration
    return out


def _labels(t: np.ndarray, pos: np.ndarray) -> list[str]:
    """What the reference does at each sample: hold, step, ramp or curve."""
    dt = np.diff(t)
    d = np.diff(pos, axis=0)
    speed = np.linalg.norm(d, axis=1) / np.maximum(dt, 1e-6)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    turn = np.abs(np.gradient(heading, t[1:])) if len(t) > 2 else np.zeros(len(d))
    labels = []
    for i in range(len(d)):
        if np.linalg.norm(d[i]) > JUMP:
            labels.append("step")
        elif speed[i] < STILL:
            labels.append("hold")
        elif turn[i] < STRAIGHT or abs(d[i, 2]) > np.linalg.norm(d[i, :2]):
            labels.append("ramp")
        else:
            labels.append("curve")
    return labels + labels[-1:]


def inferred_segments(data: FlightData) -> list[Segment]:
    """Segments from the setpoints alone, in each stretch flown in OFFBOARD."""
    data.require("ref_pos")
    out: list[Segment] = []
    spans = data.offboard_spans() or [(float(data.ref_pos.t[0]), float(data.ref_pos.t[-1]))]
    for span_start, span_end in spans:
        ref = data.ref_pos.between(span_start, span_end)
        if len(ref) < 3:
            continue
        runs: list[list] = []  # [kind, first index, last index]
        for i, label in enumerate(_labels(ref.t, ref.v)):
            if runs and (runs[-1][0] == label or (label == "hold" and runs[-1][0] == "step")):
                runs[-1][2] = i  # a step is the jump and the hold after it
            else:
                runs.append([label, i, i])
        merged: list[list] = []
        for run in runs:
            if merged and ref.t[run[2]] - ref.t[run[1]] < SHORTEST:
                merged[-1][2] = run[2]
            else:
                merged.append(run)
        for kind, a, b in merged:
            start, end = float(ref.t[a]), float(ref.t[b])
            move = None
            if kind == "step":
                move = (ref.v[max(a - 1, 0)].copy(), ref.v[b].copy())
            out.append(Segment(f"{kind} {len(out) + 1}", kind, start, end, move=move))
    return out


def find_segments(
    data: FlightData, mission_file: Path | None = None
) -> tuple[list[Segment], str, tuple[Mission, Placement] | None]:
    """The flight's segments, how they were found, and its mission with where it sits."""
    found = mission_of(data, mission_file)
    if found is None or isinstance(found, str):
        why = f" (the log's mission does not read now: {found})" if found else ""
        return inferred_segments(data), "inferred from the setpoints" + why, None
    mission, summary = found
    place = place_mission(data, mission, summary)
    how = f"mission '{mission.name}', path start {place.how}"
    return mission_segments(mission, place), how, (mission, place)
