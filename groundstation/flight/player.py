"""A trajectory as it is flown: started at a time, offset by home, paused and resumed.

Trajectories are pure functions of the time since they began, relative to home
(`groundstation.trajectories`); the player turns the flight clock's time into the setpoint
to stream (world ENU, home added), holds the point where it was paused (still in offboard),
and resumes from there. It is the streamer's source; the mission runner plays a mission's
whole path, the console one trajectory of its menu.
"""

from __future__ import annotations

import threading

import numpy as np

from groundstation.trajectories import Setpoint, Trajectory

__all__ = ["TrajectoryPlayer"]


class TrajectoryPlayer:
    """`trajectory` flown from clock time `t0`, relative to `home` (world ENU)."""

    def __init__(self, trajectory: Trajectory, home: np.ndarray, t0: float, name: str = "") -> None:
        self.trajectory = trajectory
        self.home = np.asarray(home, dtype=float).copy()
        self.t0 = t0
        self.name = name
        self._paused_at: Setpoint | None = None
        self._pause_t = 0.0
        self._lock = threading.RLock()

    @property
    def duration(self) -> float:
        """How long the trajectory lasts [s]."""
        return self.trajectory.duration

    @property
    def paused(self) -> bool:
        """Holding the point where it was paused."""
        return self._paused_at is not None

    def path_time(self, t: float) -> float:
        """Seconds into the trajectory at clock time `t` (negative before it begins)."""
        return t - self.t0

    def reference(self, t: float) -> Setpoint:
        """The setpoint at clock time `t` (world ENU): the trajectory's, or the held point."""
        with self._lock:
            if self._paused_at is not None:
                return self._paused_at
            sp = self.trajectory.sample(t - self.t0)
        return Setpoint(sp.pos + self.home, sp.vel, sp.acc, sp.yaw, sp.yaw_rate)

    def pause(self, t: float) -> None:
        """Hold the trajectory's point at `t`, at rest."""
        with self._lock:
            if self._paused_at is None:
                sp = self.reference(t)
                self._paused_at = Setpoint(sp.pos, np.zeros(3), np.zeros(3), sp.yaw)
                self._pause_t = t

    def resume(self, t: float) -> None:
        """Go on from where it was paused (the pause does not count as trajectory time)."""
        with self._lock:
            if self._paused_at is None:
                return
            self.t0 += t - self._pause_t
            self._paused_at = None

    def progress(self, t: float) -> tuple[float, float]:
        """(seconds flown, duration) at clock time `t`; a pause stops the count."""
        with self._lock:
            end = self._pause_t if self._paused_at is not None else t
            return max(0.0, end - self.t0), self.trajectory.duration

    def finished(self, t: float) -> bool:
        """The whole trajectory has been flown by clock time `t`."""
        elapsed, duration = self.progress(t)
        return elapsed >= duration
