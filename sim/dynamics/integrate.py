"""Fixed-step integration of the full model, with ground contact.

One control step (1 ms) is split into `substeps` classical RK4 steps. The motor lag of 1 ms
(Table I) and the rate loop's gain K_rp K_a = 190 make forward Euler at 1 ms unstable (model
notes); RK4 at a quarter of the motor time constant is accurate to far below a millimetre over
a 10 s flight (tests/sim/test_integrate.py halves the step to show it).

Ground contact (the ground is the plane z = 0 of the world frame): the vehicle rests without
bouncing or sinking. Resting, its position, velocity and rates are held and its attitude is
level; it lifts off when the thrust's vertical component exceeds its weight. In flight, a step
that ends below the ground ends in touchdown at z = 0, keeping the heading.
"""

from __future__ import annotations

import math

import numpy as np

from sim.dynamics.motors import rotor_wrench
from sim.dynamics.rigid_body import (
    ACC,
    IMPACT,
    N_ODE,
    NX,
    OMEGA,
    ON_GROUND,
    POS,
    QUAT,
    ROTOR,
    VEL,
    State,
    derivative,
)
from sim.jit import Record, kernel
from sim.rotation import quat_normalize

LANES = 8
"""Vehicles per tile: the physics' arrays hold a tile's vehicles side by side, each row of
the layout below `LANES` wide, so that the same arithmetic runs on all of them at once."""
ROTOR_CMD = NX
"""The rotor speed commands held over the step [rad/s], 4 rows after the state's."""
WIND_W = NX + 4
"""The wind now [m/s, world ENU], 3 rows."""
GUST_W = NX + 7
"""The wind's gust filter state [m/s, world ENU], 3 rows."""
TILE_ROWS = NX + 10


@kernel
def _level_keep_yaw(x: np.ndarray) -> None:
    qw, qx, qy, qz = x[QUAT], x[QUAT + 1], x[QUAT + 2], x[QUAT + 3]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    x[QUAT] = math.cos(0.5 * yaw)
    x[QUAT + 1] = 0.0
    x[QUAT + 2] = 0.0
    x[QUAT + 3] = math.sin(0.5 * yaw)


assert N_ODE == 17, "_ode_state, _add and _slope are written out for 17 entries"


@kernel
def _ode_state(x: np.ndarray) -> State:
    """The first `N_ODE` entries of x as a `State` tuple."""
    return (
        x[0],
        x[1],
        x[2],
        x[3],
        x[4],
        x[5],
        x[6],
        x[7],
        x[8],
        x[9],
        x[10],
        x[11],
        x[12],
        x[13],
        x[14],
        x[15],
        x[16],
    )


@kernel
def _add(s: State, a: float, k: State) -> State:
    """s + a k, entry by entry."""
    return (
        s[0] + a * k[0],
        s[1] + a * k[1],
        s[2] + a * k[2],
        s[3] + a * k[3],
        s[4] + a * k[4],
        s[5] + a * k[5],
        s[6] + a * k[6],
        s[7] + a * k[7],
        s[8] + a * k[8],
        s[9] + a * k[9],
        s[10] + a * k[10],
        s[11] + a * k[11],
        s[12] + a * k[12],
        s[13] + a * k[13],
        s[14] + a * k[14],
        s[15] + a * k[15],
        s[16] + a * k[16],
    )


@kernel
def _slope(k1: State, k2: State, k3: State, k4: State) -> State:
    """RK4's weighted slope k1 + 2 k2 + 2 k3 + k4, entry by entry."""
    return (
        k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0],
        k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1],
        k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2],
        k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3],
        k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4],
        k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5],
        k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6],
        k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7],
        k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8],
        k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9],
        k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10],
        k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11],
        k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12],
        k1[13] + 2.0 * k2[13] + 2.0 * k3[13] + k4[13],
        k1[14] + 2.0 * k2[14] + 2.0 * k3[14] + k4[14],
        k1[15] + 2.0 * k2[15] + 2.0 * k3[15] + k4[15],
        k1[16] + 2.0 * k2[16] + 2.0 * k3[16] + k4[16],
    )


@kernel
def _rk4(
    x: np.ndarray, rotor_cmd: np.ndarray, wind_W: np.ndarray, vp: Record, env: Record, h: float
) -> None:
    """One classical RK4 step of length h, the stages kept in registers (bit for bit the
    same arithmetic as on scratch arrays, a quarter faster)."""
    s = _ode_state(x)
    k1 = derivative(s, rotor_cmd, wind_W, vp, env)
    k2 = derivative(_add(s, 0.5 * h, k1), rotor_cmd, wind_W, vp, env)
    k3 = derivative(_add(s, 0.5 * h, k2), rotor_cmd, wind_W, vp, env)
    k4 = derivative(_add(s, h, k3), rotor_cmd, wind_W, vp, env)
    s = _add(s, h / 6.0, _slope(k1, k2, k3, k4))
    for i in range(N_ODE):
        x[i] = s[i]
    quat_normalize(x[QUAT : QUAT + 4])


@kernel
def _rotors_exact(x: np.ndarray, rotor_cmd: np.ndarray, vp: Record, h: float) -> None:
    """Exact first-order motor update over `h` (used while resting)."""
    a = math.exp(-h / vp.motor_tau)
    for i in range(4):
        x[ROTOR + i] = rotor_cmd[i] + (x[ROTOR + i] - rotor_cmd[i]) * a


@kernel
def _hold_on_ground(x: np.ndarray) -> None:
    for i in range(3):
        x[VEL + i] = 0.0
        x[OMEGA + i] = 0.0
    x[POS + 2] = 0.0


@kernel
def step_physics(
    x: np.ndarray,
    rotor_cmd: np.ndarray,
    wind_W: np.ndarray,
    vp: Record,
    env: Record,
    dt: float,
    substeps: int,
) -> None:
    """Advance the full model by one control step `dt` with `rotor_cmd` held (ZOH)."""
    h = dt / substeps
    v0x, v0y, v0z = x[VEL], x[VEL + 1], x[VEL + 2]
    m = vp.mass + vp.payload_mass
    for _ in range(substeps):
        if x[ON_GROUND] > 0.5:
            U1 = rotor_wrench(x[ROTOR : ROTOR + 4], vp)[0]
            if m * env.gravity >= U1:
                _rotors_exact(x, rotor_cmd, vp, h)
                _hold_on_ground(x)
                continue
            x[ON_GROUND] = 0.0
        _rk4(x, rotor_cmd, wind_W, vp, env, h)
        if x[POS + 2] < 0.0:
            x[IMPACT] = -x[VEL + 2]
            x[ON_GROUND] = 1.0
            _level_keep_yaw(x)
            _hold_on_ground(x)
    x[ACC] = (x[VEL] - v0x) / dt
    x[ACC + 1] = (x[VEL + 1] - v0y) / dt
    x[ACC + 2] = (x[VEL + 2] - v0z) / dt
