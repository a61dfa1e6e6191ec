"""A trajectory that excites the speed loop for identification: a speed signal along one
axis around a point, the position its integral (steps and a doublet come back to where they
began; a chirp ends near it).

Signals, each of amplitude `amplitude` [m/s] along `axis` (x east, y north, z up):
- `steps`: 0, +A, 0, -A, ... each held `period` seconds (the paper's attitude steps, flown
  as speed steps the loops turn into tilt steps);
- `doublet`: +A for `period`, -A for `period`, then still;
- `chirp`: A sin(2 pi f t), f sweeping from 1 / (4 period) to 2 / period.
The speed is limited to `MAX_AMPLITUDE` and the excursion from the start stays within
A x period (steps, doublet) or A x 4 period / pi (chirp: a sine's first half swing at the
lowest frequency), so a mission's geofence can check it like any path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.frames import Vector
from groundstation.trajectories.base import (
    Setpoint,
    TrajectoryError,
    one_of,
    positive,
    vec3,
)

__all__ = ["AXES", "SIGNALS", "Excite"]

SIGNALS = ("steps", "doublet", "chirp")
AXES = ("x", "y", "z")
MAX_AMPLITUDE = 1.0
"""[m/s] The largest speed an excitation asks for (z: half of it)."""
MAX_PERIOD = 60.0
"""[s] Slower than this, an excitation is a ramp."""
MAX_EXCITATION = 600.0
"""[s] The longest excitation segment."""
TABLE_DT = 0.002
"""[s] Step of the chirp's integrated position table (within a step the speed is taken as
linear, so position and speed agree to 1e-5 m/s)."""


@dataclass(frozen=True)
class Excite:
    """A speed signal along one axis, starting and ending at `start`."""

    start: Vector
    axis: str
    signal: str
    amplitude: float
    period: float
    duration: float
    yaw: float = 0.0
    _chirp_table: tuple[np.ndarray, np.ndarray] | None = field(
        init=False, repr=False, compare=False
    )
    """The chirp's speed and integrated position at every `TABLE_DT`."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec3(self.start, "start"))
        one_of(self.axis, "axis", AXES)
        one_of(self.signal, "signal", SIGNALS)
        positive(self.amplitude, "amplitude", "m/s", MAX_AMPLITUDE / (2 if self.axis == "z" else 1))
        positive(self.period, "period", "seconds", MAX_PERIOD)
        positive(self.duration, "duration", "seconds", MAX_EXCITATION)
        if self.signal == "doublet" and self.duration < 2 * self.period:
            raise TrajectoryError("duration", "a doublet needs at least two periods")
        cycles = self.duration / (4 * self.period)
        if self.signal == "steps" and (abs(cycles - round(cycles)) > 1e-6 or cycles < 0.99):
            raise TrajectoryError("duration", "steps need whole cycles: a multiple of 4 x period")
        table = None
        if self.signal == "chirp":
            t = np.arange(0.0, self.duration + 2 * TABLE_DT, TABLE_DT)
            v = self._chirp(t)[0]
            x = np.concatenate(([0.0], np.cumsum((v[1:] + v[:-1]) * 0.5 * TABLE_DT)))
            table = (v, x)
        object.__setattr__(self, "_chirp_table", table)

    def _chirp(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chirp's speed and acceleration at t."""
        f0, f1 = 0.25 / self.period, 2.0 / self.period
        phase = 2 * math.pi * (f0 * t + (f1 - f0) * t**2 / (2 * self.duration))
        rate = 2 * math.pi * (f0 + (f1 - f0) * t / self.duration)
        return self.amplitude * np.sin(phase), self.amplitude * np.cos(phase) * rate

    def _along(self, t: float) -> tuple[float, float, float]:
        """(displacement [m], speed [m/s], acceleration [m/s^2]) along the axis at t."""
        a, p = self.amplitude, self.period
        if self.signal == "chirp":
            assert self._chirp_table is not None  # built with the chirp
            speeds, xs = self._chirp_table
            k = min(int(t / TABLE_DT), len(xs) - 2)
            tau = t - k * TABLE_DT
            slope = (speeds[k + 1] - speeds[k]) / TABLE_DT
            x = xs[k] + speeds[k] * tau + 0.5 * slope * tau * tau
            v, acc = self._chirp(np.array(t))
            return float(x), float(v), float(acc)
        if self.signal == "doublet":
            if t < p:
                return a * t, a, 0.0
            if t < 2 * p:
                return a * (2 * p - t), -a, 0.0
            return 0.0, 0.0, 0.0
        cycles, tau = divmod(t, p)  # steps: 0, +A, 0, -A per period
        phase = int(cycles) % 4
        done = (0.0, 0.0, a * p, a * p)[phase]  # where the phase began
        speed = (0.0, a, 0.0, -a)[phase]
        return done + speed * tau, speed, 0.0

    def sample(self, t: float) -> Setpoint:
        """The setpoint t seconds in (at the start before 0 and after the end)."""
        t = min(max(t, 0.0), self.duration)
        x, v, acc = self._along(t)
        if t <= 0.0 or t >= self.duration:
            v = acc = 0.0  # at rest where it joins its neighbours; its own steps are the point
        d = np.zeros(3)
        d[AXES.index(self.axis)] = 1.0
        start = np.asarray(self.start)
        return Setpoint(start + x * d, v * d, acc * d, self.yaw)
