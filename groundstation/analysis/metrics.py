"""How well each segment was flown: the paper's figures of merit, from reference and response.

Per segment, with the response (the vehicle's reported position) against the reference (the
setpoints it was given) at the response's samples:
- tracking error: RMS and maximum, horizontal and 3D [m];
- steady error [m]: the final reference against the mean position over the last `SETTLE`
  seconds (or a third of a short segment), where the reference holds still there;
- overshoot [%]: for a move to a point (a step, a go-to, an altitude step), the furthest
  excursion past the target along the move, in percent of it;
- delay [s]: for a move, how much later than the reference the response gets 90 % of the
  way (as the mission checks); otherwise the time shift of the reference that best fits the
  response (the lag Figs. 7 and 8 show), searched up to `MAX_DELAY`.
A mission's own checks are evaluated again by the mission's code
(`groundstation.mission.checks`), so a report and a flight say the same.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from groundstation.analysis.flight_data import FlightData
from groundstation.analysis.segments import Placement, Segment
from groundstation.mission.checks import CheckResult, evaluate
from groundstation.mission.schema import Mission

__all__ = ["SegmentMetrics", "mission_checks", "segment_metrics"]

SETTLE = 5.0
MAX_DELAY = 3.0


@dataclass(frozen=True)
class SegmentMetrics:
    """One segment's figures (NaN where they do not apply or cannot be measured)."""

    name: str
    kind: str
    start: float
    end: float
    samples: int
    rms_h: float
    max_h: float
    rms_3d: float
    max_3d: float
    steady_error: float
    overshoot: float
    delay: float

    def row(self) -> dict[str, float | str | int]:
        """The figures as a flat mapping (for tables and JSON)."""
        return dict(self.__dict__)


def _best_shift(
    t: np.ndarray, pos: np.ndarray, ref_at: Callable[[np.ndarray], np.ndarray], moving: bool
) -> float:
    """The lag of the response behind the reference that fits it best [s] (NaN when the
    reference does not move)."""
    if not moving or len(t) < 10:
        return math.nan

    def best(shifts: np.ndarray) -> float:
        costs = []
        for s in shifts:
            ref = ref_at(t - s)
            ok = np.isfinite(ref).all(axis=1)
            mean = np.mean(np.sum((pos[ok] - ref[ok]) ** 2, axis=1)) if ok.sum() > 5 else np.inf
            costs.append(mean)
        return float(shifts[int(np.argmin(costs))])

    coarse = best(np.arange(0.0, MAX_DELAY + 1e-9, 0.1))  # then to 10 ms around it
    return best(np.arange(max(0.0, coarse - 0.1), coarse + 0.1 + 1e-9, 0.01))


def _crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    above = np.nonzero(progress >= level)[0]
    return float(t[above[0]]) if len(above) else math.nan


def segment_metrics(data: FlightData, seg: Segment) -> SegmentMetrics:
    """The figures of one segment."""
    resp = data.pos.between(seg.start, seg.end)
    t, pos = resp.t, resp.v
    ref = data.ref_pos.at(t)
    ok = np.isfinite(ref).all(axis=1)
    t, pos, ref = t[ok], pos[ok], ref[ok]
    nan = math.nan
    if len(t) == 0:
        return SegmentMetrics(seg.name, seg.kind, seg.start, seg.end, 0, *([nan] * 7))
    err_h = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)
    err_3d = np.linalg.norm(pos - ref, axis=1)
    settle = min(SETTLE, seg.duration / 3.0)
    tail = t >= seg.end - settle
    still = tail.any() and float(np.ptp(ref[tail], axis=0).max()) < 0.05
    steady = float(np.linalg.norm(pos[tail].mean(axis=0) - ref[-1])) if still else nan
    overshoot = delay = nan
    if seg.move is not None:
        a, b = seg.move
        length = float(np.linalg.norm(b - a))
        if length > 0.05:
            d = (b - a) / length
            progress = (pos - a) @ d / length
            overshoot = max(0.0, float(progress.max()) - 1.0) * 100.0
            delay = _crossing(t, progress, 0.9) - _crossing(t, (ref - a) @ d / length, 0.9)
    else:
        moving = float(np.ptp(ref, axis=0).max()) > 0.2
        delay = _best_shift(t, pos, data.ref_pos.at, moving)
    return SegmentMetrics(
        seg.name,
        seg.kind,
        seg.start,
        seg.end,
        len(t),
        float(np.sqrt(np.mean(err_h**2))),
        float(err_h.max()),
        float(np.sqrt(np.mean(err_3d**2))),
        float(err_3d.max()),
        steady,
        overshoot,
        delay,
    )


def mission_checks(data: FlightData, mission: Mission, place: Placement) -> list[CheckResult]:
    """The mission's checks on this log, as the runner evaluates them."""
    t = data.pos.t - place.t0
    keep = t <= mission.duration + 1.0
    pos = data.pos.v[keep] - place.home
    return evaluate(t[keep], pos, mission.path, [(s.name, s.checks) for s in mission.segments])
