"""Latency: a ring buffer of the true position and velocity that delayed sensors read from."""

from __future__ import annotations

import numpy as np

from sim.dynamics.rigid_body import POS, VEL
from sim.jit import Record, kernel
from sim.sensors.readings import HIST_LEN


@kernel
def history_push(s: Record, x: np.ndarray) -> None:
    """Record the current true position and velocity."""
    i = (s.hist_idx + 1) % HIST_LEN
    for j in range(3):
        s.hist[i, j] = x[POS + j]
        s.hist[i, 3 + j] = x[VEL + j]
    s.hist_idx = i


@kernel
def history_fill(s: Record, x: np.ndarray) -> None:
    """Fill the whole history with the current state (the vehicle has been here forever)."""
    for i in range(HIST_LEN):
        for j in range(3):
            s.hist[i, j] = x[POS + j]
            s.hist[i, 3 + j] = x[VEL + j]
    s.hist_idx = 0


@kernel
def history_at(s: Record, lag_steps: int, col: int) -> float:
    """The value of column `col` (0-2 position, 3-5 velocity) `lag_steps` steps ago."""
    lag = min(max(lag_steps, 0), HIST_LEN - 1)
    return s.hist[(s.hist_idx - lag) % HIST_LEN, col]
