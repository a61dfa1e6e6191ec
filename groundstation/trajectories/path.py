"""A mission's trajectory: segments flown one after the other, checked to join up.

Every segment must start where the previous one ends, at rest (the altitude step may jump
in height, as the paper's Fig. 6 does); a path that does not join is an error naming the
segment. `sample(t)` gives the setpoint and the index of the segment flown at t.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from groundstation.trajectories.base import Setpoint, Trajectory, TrajectoryError
from groundstation.trajectories.simple import AltitudeStep

__all__ = ["Path"]

JOIN_TOLERANCE = 1e-6  # [m], [m/s]


@dataclass(frozen=True)
class Path:
    """Named segments in order."""

    segments: tuple[tuple[str, Trajectory], ...]
    _ends: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise TrajectoryError("segments", "a mission needs at least one segment")
        for i in range(1, len(self.segments)):
            (prev_name, prev), (name, seg) = self.segments[i - 1], self.segments[i]
            end, start = prev.sample(prev.duration), seg.sample(0.0)
            gap = end.pos - start.pos
            if isinstance(seg, AltitudeStep):
                gap[2] = 0.0
            if np.linalg.norm(gap) > JOIN_TOLERANCE:
                raise TrajectoryError(
                    name,
                    f"starts at {np.round(start.pos, 3).tolist()} but "
                    f"{prev_name} ends at {np.round(end.pos, 3).tolist()}",
                )
            if np.linalg.norm(end.vel - start.vel) > JOIN_TOLERANCE:
                raise TrajectoryError(name, f"starts at a different speed than {prev_name} ends")
        ends = np.cumsum([seg.duration for _, seg in self.segments])
        object.__setattr__(self, "_ends", ends)

    @property
    def duration(self) -> float:
        """[s]"""
        return float(self._ends[-1])

    def start_time(self, index: int) -> float:
        """When segment `index` begins [s from the path's start]."""
        return float(self._ends[index - 1]) if index > 0 else 0.0

    def segment_at(self, t: float) -> int:
        """The index of the segment flown at t."""
        return min(bisect.bisect_right(self._ends, t), len(self.segments) - 1)

    def sample(self, t: float) -> Setpoint:
        """The setpoint at t (before 0 the start, after the end the end)."""
        i = self.segment_at(max(t, 0.0))
        return self.segments[i][1].sample(t - self.start_time(i))
