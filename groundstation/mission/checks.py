"""The checks a mission flight must pass, and the metrics behind them (the paper's Sec. V).

Metrics compare the vehicle's reported position (LOCAL_POSITION_NED, as the paper used its
logged GPS and pressure height) with the reference the ground station streamed, per segment:

- tracking error [m]: the largest horizontal distance from the reference, over the segment
  after its first `skip` seconds (Figs. 10, 11: "trajectory errors within 0.5 m");
  `tracking_error_3d` the same in three dimensions (height included);
- steady error [m]: the distance from the segment's final reference to the mean position
  over its last `settle` seconds (Figs. 6, 7);
- overshoot [%]: for a go-to or an altitude step, the furthest excursion past the target
  along the move, in percent of the move (Fig. 7);
- delay [s]: for a go-to or an altitude step, how much later than the reference the
  response gets 90 % of the way (Figs. 6, 7; Fig. 8's "about 1 s of delay").

Pure functions of arrays; the runner feeds them, `groundstation report` will too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.param_schema import param, validate
from groundstation.trajectories import AltitudeStep, GoTo, Path

__all__ = ["CheckResult", "Checks", "evaluate", "segment_metrics"]

MOVE_CHECKS = ("overshoot", "delay")
"""Checks that need a move with a target (a go-to, an altitude step)."""
UNITS = {
    "tracking_error": "m",
    "tracking_error_3d": "m",
    "steady_error": "m",
    "overshoot": "%",
    "delay": "s",
}
"""Every check, and its unit."""


@dataclass(frozen=True)
class Checks:
    """A segment's checks; a limit left out is not checked."""

    SECTION = "checks"

    tracking_error: float | None = param(
        None, "m", "largest horizontal distance from the reference", gt=0, max=100
    )
    tracking_error_3d: float | None = param(
        None, "m", "largest distance from the reference, height included", gt=0, max=100
    )
    steady_error: float | None = param(
        None, "m", "final error, averaged over `settle`", gt=0, max=100
    )
    overshoot: float | None = param(None, "%", "excursion past the target", gt=0, max=1000)
    delay: float | None = param(
        None, "s", "lag of the response behind the reference", gt=0, max=600
    )
    settle: float = param(5.0, "s", "averaging window of the steady error", gt=0, max=600)
    skip: float = param(
        0.0, "s", "seconds at the segment's start not held to the tracking error", min=0, max=600
    )

    def __post_init__(self) -> None:
        validate(self)

    def limits(self) -> dict[str, float]:
        """The checks asked for: name -> limit."""
        return {name: getattr(self, name) for name in UNITS if getattr(self, name) is not None}


@dataclass(frozen=True)
class CheckResult:
    """One check of one segment: the limit, what was measured, and the verdict."""

    segment: str
    check: str
    limit: float
    value: float
    unit: str

    @property
    def passed(self) -> bool:
        """Measured within the limit (a metric that could not be measured fails)."""
        return math.isfinite(self.value) and self.value <= self.limit


def _move_of(traj: object) -> tuple[np.ndarray, np.ndarray] | None:
    """(start, target) of a go-to or altitude step, else None."""
    if isinstance(traj, GoTo):
        return np.asarray(traj.start), np.asarray(traj.end)
    if isinstance(traj, AltitudeStep):
        p = np.asarray(traj.position)
        return p, np.array([p[0], p[1], traj.height])
    return None


def _crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    above = np.nonzero(progress >= level)[0]
    return float(t[above[0]]) if len(above) else math.nan


def segment_metrics(
    t: np.ndarray,
    pos: np.ndarray,
    path: Path,
    index: int,
    checks: Checks,
    ref: np.ndarray | None = None,
) -> dict[str, float]:
    """Every metric of segment `index` from samples (t [s from the path's start], pos (n, 3)
    world ENU); `ref`, the path's positions at `t`, when the caller has them already. A
    metric with no sample to measure it is NaN."""
    t = np.asarray(t, float)
    pos = np.asarray(pos, float)
    start = path.start_time(index)
    traj = path.segments[index][1]
    end = start + traj.duration
    last = index == len(path.segments) - 1
    inside = (t >= start) & ((t <= end) if last else (t < end))
    out: dict[str, float] = {}
    if ref is not None:
        ref = np.asarray(ref, float)[inside]
    elif inside.any():
        ref = np.array([traj.sample(x - start).pos for x in t[inside]])
    else:
        ref = np.zeros((0, 3))
    tracked = inside & (t >= start + checks.skip)
    if tracked.any():
        err = pos[tracked] - ref[tracked[inside]]
        out["tracking_error"] = float(np.linalg.norm(err[:, :2], axis=1).max())
        out["tracking_error_3d"] = float(np.linalg.norm(err, axis=1).max())
    else:
        out["tracking_error"] = out["tracking_error_3d"] = math.nan
    final = traj.sample(traj.duration).pos
    tail = inside & (t >= end - checks.settle)
    out["steady_error"] = (
        float(np.linalg.norm(pos[tail].mean(axis=0) - final)) if tail.any() else math.nan
    )
    move = _move_of(traj)
    if move is not None and inside.any():
        a, b = move
        length = float(np.linalg.norm(b - a))
        d = (b - a) / length
        progress = (pos[inside] - a) @ d / length
        ref_progress = (ref - a) @ d / length
        out["overshoot"] = max(0.0, float(progress.max()) - 1.0) * 100.0
        out["delay"] = _crossing(t[inside], progress, 0.9) - _crossing(t[inside], ref_progress, 0.9)
    else:
        out["overshoot"] = out["delay"] = math.nan
    return out


def evaluate(
    t: np.ndarray,
    pos: np.ndarray,
    path: Path,
    segments: list[tuple[str, Checks]],
    ref: np.ndarray | None = None,
) -> list[CheckResult]:
    """Every check of every segment (`segments` pairs each segment's name with its checks;
    `ref` as for `segment_metrics`)."""
    results = []
    for index, (name, checks) in enumerate(segments):
        limits = checks.limits()
        if not limits:
            continue
        metrics = segment_metrics(t, pos, path, index, checks, ref)
        for check, limit in limits.items():
            results.append(CheckResult(name, check, limit, metrics[check], UNITS[check]))
    return results
