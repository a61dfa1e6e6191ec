"""Barometer: height above the take-off point with latency, white noise and a slow drift."""

from __future__ import annotations

import math

import numpy as np

from sim.jit import Record, kernel
from sim.sensors.delay import history_at


@kernel
def baro_sample(s: Record, sp: Record, dt_sample: float, lag_steps: int, noise: np.ndarray) -> None:
    """Take one barometer sample; `noise` holds two standard normal draws."""
    on = sp.baro_noise
    a = math.exp(-dt_sample / sp.baro_drift_tau)
    s.baro_drift = a * s.baro_drift + sp.baro_drift_std * math.sqrt(1.0 - a * a) * noise[1] * on
    z = history_at(s, lag_steps, 2)
    s.baro_height = z + s.baro_drift + on * sp.baro_noise_std * noise[0]
    s.baro_seq += 1.0
