"""The full model's state derivative: rigid body (eq. 3 corrected), rotors, gravity, drag.

State vector x (float64, world ENU, body FLU; see `STATE_LAYOUT`):
    x[0:3]   pos_W        position [m]
    x[3:6]   vel_W        velocity [m/s]
    x[6:10]  q_WB         attitude quaternion (w, x, y, z), body to world
    x[10:13] omega_B      body angular rates [rad/s] (not Euler-angle rates)
    x[13:17] rotor_speed  w_1..w_4 [rad/s]
    x[17]    on_ground    1 while resting on the ground (contact, see `sim.dynamics.integrate`)
    x[18:21] acc_W        mean acceleration over the last control step [m/s^2] (for the IMU)
    x[21]    impact_speed vertical speed at the last touchdown [m/s]

Equations (model notes' correction of eq. 3): m r_ddot = R_WB [0 0 U1]^T - [0 0 m g]^T + D,
in the world frame; I w_dot = tau - w x (I w + h_r) in the body frame, with h_r = J_r
(w2 + w4 - w1 - w3) e_z the rotors' angular momentum (rotors 1 and 3 spin clockwise seen from
above, so their drag moment on the body is positive, eq. 2); q_dot = q (x) (0, w) / 2;
w_i_dot = (w_i_cmd - w_i) / tau_m.
"""

from __future__ import annotations

import numpy as np

from sim.dynamics.aero import drag_force_W
from sim.dynamics.motors import rotor_wrench
from sim.jit import Record, kernel
from sim.rotation import rot_from_quat_into

POS, VEL, QUAT, OMEGA, ROTOR = 0, 3, 6, 10, 13
N_ODE = 17
"""Entries integrated by the ODE solver; the rest are contact and bookkeeping."""
ON_GROUND, ACC, IMPACT = 17, 18, 21
NX = 22
STATE_LAYOUT = {
    "pos_W": (POS, 3),
    "vel_W": (VEL, 3),
    "q_WB": (QUAT, 4),
    "omega_B": (OMEGA, 3),
    "rotor_speed": (ROTOR, 4),
    "on_ground": (ON_GROUND, 1),
    "acc_W": (ACC, 3),
    "impact_speed": (IMPACT, 1),
}


@kernel
def derivative(
    x: np.ndarray,
    rotor_cmd: np.ndarray,
    wind_W: np.ndarray,
    vp: Record,
    env: Record,
    dx: np.ndarray,
    R: np.ndarray,
) -> None:
    """Write dx/dt of the first `N_ODE` entries of `x` into `dx` (R: 3x3 scratch)."""
    rot_from_quat_into(x[QUAT : QUAT + 4], R)
    w1, w2, w3, w4 = x[ROTOR], x[ROTOR + 1], x[ROTOR + 2], x[ROTOR + 3]
    U1, U2, U3, U4 = rotor_wrench(x[ROTOR : ROTOR + 4], vp)
    m = vp.mass + vp.payload_mass
    dfx, dfy, dfz = drag_force_W(
        x[VEL] - wind_W[0],
        x[VEL + 1] - wind_W[1],
        x[VEL + 2] - wind_W[2],
        R,
        w1 + w2 + w3 + w4,
        vp,
        env.air_density,
    )
    dx[POS] = x[VEL]
    dx[POS + 1] = x[VEL + 1]
    dx[POS + 2] = x[VEL + 2]
    dx[VEL] = (R[0, 2] * U1 + dfx) / m
    dx[VEL + 1] = (R[1, 2] * U1 + dfy) / m
    dx[VEL + 2] = (R[2, 2] * U1 + dfz) / m - env.gravity
    p, qq, r = x[OMEGA], x[OMEGA + 1], x[OMEGA + 2]
    qw, qx, qy, qz = x[QUAT], x[QUAT + 1], x[QUAT + 2], x[QUAT + 3]
    dx[QUAT] = 0.5 * (-qx * p - qy * qq - qz * r)
    dx[QUAT + 1] = 0.5 * (qw * p + qy * r - qz * qq)
    dx[QUAT + 2] = 0.5 * (qw * qq - qx * r + qz * p)
    dx[QUAT + 3] = 0.5 * (qw * r + qx * qq - qy * p)
    ix, iy, iz = vp.ixx, vp.iyy, vp.izz
    h_r = vp.rotor_inertia * (w2 + w4 - w1 - w3)
    # w x (I w + h_r e_z)
    hx, hy, hz = ix * p, iy * qq, iz * r + h_r
    cx = qq * hz - r * hy
    cy = r * hx - p * hz
    cz = p * hy - qq * hx
    dx[OMEGA] = (U2 - cx) / ix
    dx[OMEGA + 1] = (U3 - cy) / iy
    dx[OMEGA + 2] = (U4 - cz) / iz
    inv_tau = 1.0 / vp.motor_tau
    dx[ROTOR] = (rotor_cmd[0] - w1) * inv_tau
    dx[ROTOR + 1] = (rotor_cmd[1] - w2) * inv_tau
    dx[ROTOR + 2] = (rotor_cmd[2] - w3) * inv_tau
    dx[ROTOR + 3] = (rotor_cmd[3] - w4) * inv_tau
