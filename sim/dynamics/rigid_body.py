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

from typing import TypeAlias

import numpy as np

from sim.dynamics.aero import drag_force_W
from sim.dynamics.motors import rotor_wrench
from sim.jit import Record, kernel
from sim.rotation import rot_rows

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


State: TypeAlias = tuple[float, ...]
"""The first `N_ODE` entries of x as a tuple of floats: the physics' inner loop keeps the
state in registers (a view or a scratch array per evaluation costs as much as the algebra)."""


@kernel
def derivative(
    s: State, rotor_cmd: np.ndarray, wind_W: np.ndarray, vp: Record, env: Record
) -> State:
    """dx/dt of the ODE state `s` (the first `N_ODE` entries of x, as a tuple)."""
    vx, vy, vz = s[VEL], s[VEL + 1], s[VEL + 2]
    qw, qx, qy, qz = s[QUAT], s[QUAT + 1], s[QUAT + 2], s[QUAT + 3]
    p, qq, r = s[OMEGA], s[OMEGA + 1], s[OMEGA + 2]
    w1, w2, w3, w4 = s[ROTOR], s[ROTOR + 1], s[ROTOR + 2], s[ROTOR + 3]
    R = rot_rows((qw, qx, qy, qz))
    U1, U2, U3, U4 = rotor_wrench((w1, w2, w3, w4), vp)
    m = vp.mass + vp.payload_mass
    dfx, dfy, dfz = drag_force_W(
        vx - wind_W[0],
        vy - wind_W[1],
        vz - wind_W[2],
        R,
        w1 + w2 + w3 + w4,
        vp,
        env.air_density,
    )
    ix, iy, iz = vp.ixx, vp.iyy, vp.izz
    h_r = vp.rotor_inertia * (w2 + w4 - w1 - w3)
    # w x (I w + h_r e_z)
    hx, hy, hz = ix * p, iy * qq, iz * r + h_r
    cx = qq * hz - r * hy
    cy = r * hx - p * hz
    cz = p * hy - qq * hx
    inv_tau = 1.0 / vp.motor_tau
    return (
        vx,
        vy,
        vz,
        (R[0][2] * U1 + dfx) / m,
        (R[1][2] * U1 + dfy) / m,
        (R[2][2] * U1 + dfz) / m - env.gravity,
        0.5 * (-qx * p - qy * qq - qz * r),
        0.5 * (qw * p + qy * r - qz * qq),
        0.5 * (qw * qq - qx * r + qz * p),
        0.5 * (qw * r + qx * qq - qy * p),
        (U2 - cx) / ix,
        (U3 - cy) / iy,
        (U4 - cz) / iz,
        (rotor_cmd[0] - w1) * inv_tau,
        (rotor_cmd[1] - w2) * inv_tau,
        (rotor_cmd[2] - w3) * inv_tau,
        (rotor_cmd[3] - w4) * inv_tau,
    )
