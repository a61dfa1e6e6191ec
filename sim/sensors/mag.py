"""Magnetometer: the Earth's field direction (unit vector) seen in the body frame, with noise."""

from __future__ import annotations

import math

import numpy as np

from sim.dynamics.rigid_body import QUAT
from sim.jit import Record, kernel
from sim.rotation import rot_rows


@kernel
def field_W(env: Record) -> tuple[float, float, float]:
    """Unit field vector in the world ENU frame from inclination and declination."""
    inc = math.radians(env.mag_inclination_deg)
    dec = math.radians(env.mag_declination_deg)
    return math.cos(inc) * math.sin(dec), math.cos(inc) * math.cos(dec), -math.sin(inc)


@kernel
def mag_sample(
    s: Record, x: np.ndarray, sp: Record, field: tuple[float, float, float], noise: np.ndarray
) -> None:
    """Take one magnetometer sample of the world's field `field` (`field_W`); `noise` holds
    three standard normal draws."""
    R = rot_rows((x[QUAT], x[QUAT + 1], x[QUAT + 2], x[QUAT + 3]))  # no array made
    mx, my, mz = field
    on = sp.mag_noise
    for i in range(3):
        s.mag[i] = R[0][i] * mx + R[1][i] * my + R[2][i] * mz + on * sp.mag_noise_std * noise[i]
    s.mag_seq += 1.0
