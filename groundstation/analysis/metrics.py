"""How well each segment was flown: the paper's figures of merit, from reference and response.

Per segment, with the response (the vehicle's reported position and velocity) against the
reference (the setpoints it was given, each held until the next, as the vehicle holds it;
interpolated between them where a time shift is fitted) at the response's samples:
- tracking error: RMS and maximum, horizontal and 3D [m];
- vertical error: the largest height off the reference [m] (a climb on a level leg);
- steady error [m]: the final reference against the mean position over the last seconds (the
  segment's own `settle`, as its checks take it, else `SETTLE` or a third of a short
  segment), where the reference ends still;
- overshoot [%]: for a move to a point (a step, a go-to, an altitude step), the furthest
  excursion past the target along the move, in percent of it;
- delay [s]: for a move, how much later than the reference the response gets 90 % of the
  way (as the mission checks, between samples interpolated); otherwise the time shift of the
  reference that best fits the response (the lag Figs. 7 and 8 show), searched within
  +-`MAX_DELAY`; negative, the response leads;
- speed error: RMS and maximum of the horizontal velocity off the reference's [m/s], and
  the speed delay: the time shift of the reference velocity that best fits the response's
  (Fig. 8), where the reference velocity changes;
- where the log has the simulator's true position (`FlightData.true_pos`), the same tracking
  error of the truth (`true_rms_h` ...), against the same reference: what the estimate's
  own error leaves out (its GPS latency, docs/calibration.md). The checks judge the
  estimate, as the paper's logged position.
`notes` says in words what a number alone would hide: a lead, a level leg flown off its
height. A mission's own checks are evaluated again by the mission's code
(`groundstation.mission.checks`), so a report and a flight judge alike.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from groundstation.analysis.flight_data import FlightData, Series
from groundstation.analysis.segments import Placement, Segment
from groundstation.mission.checks import CheckResult, evaluate
from groundstation.mission.schema import Mission

__all__ = ["SegmentMetrics", "delay_text", "mission_checks", "notes", "segment_metrics"]

SETTLE = 5.0
MAX_DELAY = 3.0
STILL = 0.05
"""[m] The reference ends still if it moves less than this over its last second."""
LEVEL = 0.05
"""[m] A segment whose reference height varies less than this is level."""
OFF_HEIGHT = 0.3
"""[m] A level segment flown further than this off its height is noted."""
MOVING = 0.2
"""[m or m/s] A reference that varies less than this has no delay to measure."""
GUARD = 0.03
"""[s] A segment's last samples left out: the next segment's reference may begin there."""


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
    max_v: float = math.nan
    """[m] The largest vertical error."""
    rms_speed: float = math.nan
    max_speed: float = math.nan
    speed_delay: float = math.nan
    level: bool = False
    """The reference holds its height over the segment."""
    true_rms_h: float = math.nan
    """[m] The true position's tracking error, as `rms_h` ... (NaN: no truth in the log)."""
    true_max_h: float = math.nan
    true_rms_3d: float = math.nan
    true_max_3d: float = math.nan

    TRUTH = ("true_rms_h", "true_max_h", "true_rms_3d", "true_max_3d")
    """The figures of the truth, which a log without it does not have."""

    def row(self, truth: bool = True) -> dict[str, float | str | int | bool]:
        """The figures as a flat mapping (for tables and JSON); without the truth's unless
        `truth`."""
        return {k: v for k, v in self.__dict__.items() if truth or k not in self.TRUTH}


def delay_text(delay: float, digits: int = 3) -> str:
    """A delay in words: a negative one is a lead."""
    if delay < 0:
        return f"{delay:.{digits}f} s (a lead: the response ahead of the reference)"
    return f"{delay:.{digits}f} s"


def notes(m: SegmentMetrics) -> list[str]:
    """What the segment's numbers hide, in words."""
    out = []
    if m.delay < 0:
        out.append(f"{m.name}: delay {delay_text(m.delay)}")
    if m.speed_delay < 0:
        out.append(f"{m.name}: speed delay {delay_text(m.speed_delay)}")
    if m.level and m.max_v > OFF_HEIGHT:
        out.append(
            f"{m.name}: {m.max_v:.2f} m off its height on a level segment "
            f"(more than {OFF_HEIGHT:g} m)"
        )
    return out


def _best_shift(
    t: np.ndarray, resp: np.ndarray, ref_at: Callable[[np.ndarray], np.ndarray], moving: bool
) -> float:
    """The lag of the response behind the reference that fits it best [s], within
    +-`MAX_DELAY` (NaN when the reference does not move)."""
    if not moving or len(t) < 10:
        return math.nan

    def best(shifts: np.ndarray) -> float:
        costs = []
        for s in shifts:
            ref = ref_at(t - s)
            ok = np.isfinite(ref).all(axis=1)
            mean = np.mean(np.sum((resp[ok] - ref[ok]) ** 2, axis=1)) if ok.sum() > 5 else np.inf
            costs.append(mean)
        return float(shifts[int(np.argmin(costs))])

    coarse = best(np.arange(-MAX_DELAY, MAX_DELAY + 1e-9, 0.1))  # then to 10 ms around it
    return best(np.arange(coarse - 0.1, coarse + 0.1 + 1e-9, 0.01))


def _crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    """When `progress` first reaches `level`, interpolated between the samples around it."""
    above = np.nonzero(progress >= level)[0]
    if not len(above):
        return math.nan
    i = int(above[0])
    if i == 0 or progress[i] == progress[i - 1]:
        return float(t[i])
    f = (level - progress[i - 1]) / (progress[i] - progress[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


def _speed(data: FlightData, seg: Segment) -> tuple[float, float, float]:
    """RMS and maximum horizontal speed error [m/s], and the speed delay [s]."""
    resp = data.vel.between(seg.start, seg.end)
    ref = data.ref_vel.held(resp.t)
    ok = np.isfinite(ref[:, :2]).all(axis=1) & (resp.t < seg.end - GUARD)
    if ok.sum() < 2:
        return math.nan, math.nan, math.nan
    t, vel, ref = resp.t[ok], resp.v[ok, :2], ref[ok, :2]
    err = np.linalg.norm(vel - ref, axis=1)
    moving = float(np.ptp(ref, axis=0).max()) > MOVING

    def ref_at(x: np.ndarray) -> np.ndarray:
        return data.ref_vel.at(x)[:, :2]

    delay = _best_shift(t, vel, ref_at, moving)
    return float(np.sqrt(np.mean(err**2))), float(err.max()), delay


def _tracked(
    data: FlightData, response: Series, seg: Segment
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The times, positions and references of `response` in the segment: not the last
    samples, where the reference may already be the next segment's (a step's jump, laid on
    the log's clock within a sample of the boundary)."""
    resp = response.between(seg.start, seg.end)
    ref = data.ref_pos.held(resp.t)
    ok = np.isfinite(ref).all(axis=1) & (resp.t < seg.end - GUARD)
    return resp.t[ok], resp.v[ok], ref[ok]


def _truth(data: FlightData, seg: Segment) -> tuple[float, float, float, float]:
    """The true position's RMS and maximum tracking error, horizontal and 3D [m] (NaN
    without the truth)."""
    _, pos, ref = _tracked(data, data.true_pos, seg)
    if len(pos) == 0:
        return (math.nan,) * 4
    err_h = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)
    err_3d = np.linalg.norm(pos - ref, axis=1)
    rms = np.sqrt(np.mean(err_h**2)), np.sqrt(np.mean(err_3d**2))
    return float(rms[0]), float(err_h.max()), float(rms[1]), float(err_3d.max())


def segment_metrics(data: FlightData, seg: Segment) -> SegmentMetrics:
    """The figures of one segment."""
    t, pos, ref = _tracked(data, data.pos, seg)
    nan = math.nan
    if len(t) == 0:
        return SegmentMetrics(seg.name, seg.kind, seg.start, seg.end, 0, *(nan,) * 7)
    err_h = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)
    err_3d = np.linalg.norm(pos - ref, axis=1)
    settle = seg.checks.settle if seg.checks is not None else min(SETTLE, seg.duration / 3.0)
    tail = t >= seg.end - settle
    last = t >= seg.end - 1.0
    still = last.any() and float(np.ptp(ref[last], axis=0).max()) < STILL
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
        moving = float(np.ptp(ref, axis=0).max()) > MOVING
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
        float(np.abs(pos[:, 2] - ref[:, 2]).max()),
        *_speed(data, seg),
        float(np.ptp(ref[:, 2])) < LEVEL,
        *_truth(data, seg),
    )


def mission_checks(data: FlightData, mission: Mission, place: Placement) -> list[CheckResult]:
    """The mission's checks on this log, as the runner evaluates them."""
    t = data.pos.t - place.t0
    keep = t <= mission.duration + 1.0
    pos = data.pos.v[keep] - place.home
    return evaluate(t[keep], pos, mission.path, [(s.name, s.checks) for s in mission.segments])
