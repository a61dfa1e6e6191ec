"""The reduced (identified) model: the paper's Fig. 4 loop with the transfer functions of
eqs. 12 and 14 and their integrators, for controller design and the Fig. 5 comparison.

Per axis: rate command u -> C(s) = K_a / (tau_m s + 1) -> angular acceleration -> 1/s -> rate
-> 1/s -> attitude; per horizontal world axis: attitude -> STF(s) = K_s / (tau_s s + 1)
e^(-L s) -> speed -> 1/s -> position, the attitude being the tilt towards that axis (eq. 4 at
small angles). Height follows eq. 4's z_ddot = U1 cos(phi) cos(theta) / m - g. The model's
outputs are what the controllers see, as in the paper's simulation: no sensors, no wind.
Selected with `SimVehicle(model="reduced")`; stepped by `sim.step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.param_schema import param, validate
from sim.jit import Record, kernel
from sim.rotation import quat_from_euler

__all__ = ["DELAY_LEN", "NR", "ReducedParams", "reduced_step"]

PAPER = "paper eq. 14 (means of Table II)"


@dataclass(frozen=True)
class ReducedParams:
    """The identified models' parameters (eqs. 12 and 14)."""

    SECTION = "reduced"

    rate_gain: float = param(19.0, "rad/s^2", "K_a of C(s)", gt=0, max=1000, source="paper eq. 12")
    rate_tau: float = param(0.001, "s", "tau_m of C(s)", gt=0, max=1, source="paper eq. 12")
    speed_gain: float = param(11.7, "m/s/rad", "K_s of STF(s)", gt=0, max=1000, source=PAPER)
    speed_tau: float = param(1.6, "s", "tau_s of STF(s)", gt=0, max=100, source=PAPER)
    speed_delay: float = param(0.7, "s", "delay L of STF(s)", min=0, max=2.0, source=PAPER)

    def __post_init__(self) -> None:
        validate(self)


# reduced state layout
R_ACC, R_RATE, R_ATT, R_VND, R_V, R_POS, R_VZ, R_GROUND, R_IDX = 0, 3, 6, 9, 11, 13, 16, 17, 18
NR = 19
DELAY_LEN = 2048
"""Delay line length in steps (2 s at 1 kHz)."""


@kernel
def reduced_step(
    r: np.ndarray,
    delay: np.ndarray,
    u: np.ndarray,
    U1: float,
    armed: bool,
    rp: Record,
    mass: float,
    g: float,
    dt: float,
    e: Record,
) -> None:
    """Advance the reduced model by `dt` and write its outputs into the estimate record `e`."""
    a = math.exp(-dt / rp.rate_tau)
    for i in range(3):
        target = rp.rate_gain * u[i] if armed else 0.0
        r[R_ACC + i] = target + (r[R_ACC + i] - target) * a
    grounded = r[R_GROUND] > 0.5
    roll, pitch = r[R_ATT], r[R_ATT + 1]
    lift = U1 * math.cos(roll) * math.cos(pitch) / mass - g
    if grounded and lift > 0.0:
        grounded = False
        r[R_GROUND] = 0.0
    if grounded:
        for i in range(3):
            r[R_RATE + i] = 0.0
        r[R_ATT] = 0.0
        r[R_ATT + 1] = 0.0
        r[R_VZ] = 0.0
        r[R_VND] = r[R_VND + 1] = 0.0
    else:
        for i in range(3):
            r[R_RATE + i] += r[R_ACC + i] * dt
            r[R_ATT + i] += r[R_RATE + i] * dt
        r[R_VZ] += lift * dt
        r[R_POS + 2] += r[R_VZ] * dt
        if r[R_POS + 2] < 0.0:
            r[R_POS + 2] = 0.0
            r[R_VZ] = 0.0
            r[R_GROUND] = 1.0
    yaw = r[R_ATT + 2]
    cy, sy = math.cos(yaw), math.sin(yaw)
    tilt_x = cy * r[R_ATT + 1] + sy * r[R_ATT]
    tilt_y = sy * r[R_ATT + 1] - cy * r[R_ATT]
    b = math.exp(-dt / rp.speed_tau)
    if not grounded:
        r[R_VND] = rp.speed_gain * tilt_x + (r[R_VND] - rp.speed_gain * tilt_x) * b
        r[R_VND + 1] = rp.speed_gain * tilt_y + (r[R_VND + 1] - rp.speed_gain * tilt_y) * b
    idx = (int(r[R_IDX]) + 1) % DELAY_LEN
    r[R_IDX] = idx
    delay[idx, 0] = r[R_VND]
    delay[idx, 1] = r[R_VND + 1]
    lag = min(int(round(rp.speed_delay / dt)), DELAY_LEN - 1)
    old = (idx - lag) % DELAY_LEN
    r[R_V] = 0.0 if grounded else delay[old, 0]
    r[R_V + 1] = 0.0 if grounded else delay[old, 1]
    r[R_POS] += r[R_V] * dt
    r[R_POS + 1] += r[R_V + 1] * dt
    for i in range(3):
        e.pos[i] = r[R_POS + i]
        e.euler[i] = r[R_ATT + i]
        e.omega[i] = r[R_RATE + i]
    e.vel[0], e.vel[1], e.vel[2] = r[R_V], r[R_V + 1], r[R_VZ]
    e.q[:] = quat_from_euler(r[R_ATT], r[R_ATT + 1], r[R_ATT + 2])
    e.initialized = 1.0
