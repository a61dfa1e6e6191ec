"""GPS: position and velocity at a low rate (5 Hz), late by a latency, with noise and drift.

The horizontal position also wanders slowly (first-order Gauss-Markov), as a real receiver's
does; that error is invisible to the vehicle and shows up as a true tracking error.
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import Record, kernel
from sim.sensors.delay import history_at


@kernel
def gps_sample(s: Record, sp: Record, dt_sample: float, lag_steps: int, noise: np.ndarray) -> None:
    """Take one fix; `noise` holds eight standard normal draws (pos 3, vel 3, drift 2)."""
    on = sp.gps_noise
    a = math.exp(-dt_sample / sp.gps_drift_tau)
    b = sp.gps_drift_std * math.sqrt(1.0 - a * a) * on
    for i in range(2):
        s.gps_drift[i] = a * s.gps_drift[i] + b * noise[6 + i]
    for i in range(3):
        std = sp.gps_pos_noise_std if i < 2 else sp.gps_alt_noise_std
        drift = s.gps_drift[i] if i < 2 else 0.0
        s.gps_pos[i] = history_at(s, lag_steps, i) + drift + on * std * noise[i]
        s.gps_vel[i] = history_at(s, lag_steps, 3 + i) + on * sp.gps_vel_noise_std * noise[3 + i]
    s.gps_seq += 1.0
