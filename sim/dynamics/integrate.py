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
    OMEGA,
    ON_GROUND,
    POS,
    QUAT,
    ROTOR,
    VEL,
    derivative,
)
from sim.jit import Record, kernel
from sim.rotation import quat_normalize


@kernel
def _level_keep_yaw(x: np.ndarray) -> None:
    qw, qx, qy, qz = x[QUAT], x[QUAT + 1], x[QUAT + 2], x[QUAT + 3]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    x[QUAT] = math.cos(0.5 * yaw)
    x[QUAT + 1] = 0.0
    x[QUAT + 2] = 0.0
    x[QUAT + 3] = math.sin(0.5 * yaw)


@kernel
def _rk4(
    x: np.ndarray,
    rotor_cmd: np.ndarray,
    wind_W: np.ndarray,
    vp: Record,
    env: Record,
    h: float,
    work: np.ndarray,
) -> None:
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    R = work[5, :9].reshape((3, 3))
    derivative(x, rotor_cmd, wind_W, vp, env, k1, R)
    for i in range(N_ODE):
        xt[i] = x[i] + 0.5 * h * k1[i]
    derivative(xt, rotor_cmd, wind_W, vp, env, k2, R)
    for i in range(N_ODE):
        xt[i] = x[i] + 0.5 * h * k2[i]
    derivative(xt, rotor_cmd, wind_W, vp, env, k3, R)
    for i in range(N_ODE):
        xt[i] = x[i] + h * k3[i]
    derivative(xt, rotor_cmd, wind_W, vp, env, k4, R)
    for i in range(N_ODE):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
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
def make_work() -> np.ndarray:
    """Scratch space for `step_physics` (allocate once, reuse every step): four RK4 slopes,
    a trial state and a rotation matrix."""
    return np.zeros((6, N_ODE))


@kernel
def step_physics(
    x: np.ndarray,
    rotor_cmd: np.ndarray,
    wind_W: np.ndarray,
    vp: Record,
    env: Record,
    dt: float,
    substeps: int,
    work: np.ndarray,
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
        _rk4(x, rotor_cmd, wind_W, vp, env, h, work)
        if x[POS + 2] < 0.0:
            x[IMPACT] = -x[VEL + 2]
            x[ON_GROUND] = 1.0
            _level_keep_yaw(x)
            _hold_on_ground(x)
    x[ACC] = (x[VEL] - v0x) / dt
    x[ACC + 1] = (x[VEL + 1] - v0y) / dt
    x[ACC + 2] = (x[VEL + 2] - v0z) / dt
