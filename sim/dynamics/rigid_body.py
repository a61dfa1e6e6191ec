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
above, so their drag moment on the body is positive, eq. 2); q_dot = q (x) (0, w) / 2.
The rotors follow their commands with the motors' first-order lag, w_i_dot = (w_i_cmd -
w_i) / tau_m, which `sim.dynamics.integrate` solves exactly; `derivative` is the rest.
"""

from __future__ import annotations

from typing import NamedTuple, TypeAlias

from sim.dynamics.aero import drag_force_W
from sim.dynamics.motors import rotor_wrench_sq
from sim.jit import Record, inline_kernel, kernel
from sim.rotation import rot_rows

POS, VEL, QUAT, OMEGA, ROTOR = 0, 3, 6, 10, 13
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


Body: TypeAlias = tuple[float, ...]
"""The rigid body's part of x, its first `N_BODY` entries (position, velocity, attitude,
rates), as a tuple of floats: the integrator keeps them in registers."""
N_BODY = ROTOR


class Airframe(NamedTuple):
    """The constants the derivative reads: the vehicle's (`sim.params.VehicleParams`' fields
    of the same names) and the air's and gravity's (`EnvironmentParams`')."""

    mass: float
    payload_mass: float
    ixx: float
    iyy: float
    izz: float
    arm_length: float
    k_thrust: float
    k_moment: float
    rotor_inertia: float
    rotor_drag: float
    drag_coefficient: float
    area_top: float
    area_side: float
    air_density: float
    gravity: float


@kernel
def airframe(vp: Record, env: Record) -> Airframe:
    """The `Airframe` of a vehicle record and an environment record."""
    return Airframe(
        vp.mass,
        vp.payload_mass,
        vp.ixx,
        vp.iyy,
        vp.izz,
        vp.arm_length,
        vp.k_thrust,
        vp.k_moment,
        vp.rotor_inertia,
        vp.rotor_drag,
        vp.drag_coefficient,
        vp.area_top,
        vp.area_side,
        env.air_density,
        env.gravity,
    )


@inline_kernel
def derivative(
    s: Body,
    w: tuple[float, float, float, float],
    sq: tuple[float, float, float, float],
    wind_W: tuple[float, float, float],
    p: Airframe,
) -> Body:
    """d/dt of the rigid body `s` (the first `N_BODY` entries of x, a tuple) with rotor
    speeds `w` [rad/s], their squares `sq` and the wind `wind_W` [m/s, world].

    The rotors' thrusts and moments are linear in `sq`, their momentum and drag in `w`: the
    two are separate so that the integrator can give each the value that makes its average
    over a step exact (`sim.dynamics.integrate`); for the derivative at one instant,
    `sq` is w * w."""
    vx, vy, vz = s[VEL], s[VEL + 1], s[VEL + 2]
    qw, qx, qy, qz = s[QUAT], s[QUAT + 1], s[QUAT + 2], s[QUAT + 3]
    pr, qr, rr = s[OMEGA], s[OMEGA + 1], s[OMEGA + 2]
    w1, w2, w3, w4 = w
    R = rot_rows((qw, qx, qy, qz))
    U1, U2, U3, U4 = rotor_wrench_sq(sq, p)
    m = p.mass + p.payload_mass
    dfx, dfy, dfz = drag_force_W(
        vx - wind_W[0], vy - wind_W[1], vz - wind_W[2], R, w1 + w2 + w3 + w4, p, p.air_density
    )
    ix, iy, iz = p.ixx, p.iyy, p.izz
    h_r = p.rotor_inertia * (w2 + w4 - w1 - w3)
    # w x (I w + h_r e_z)
    hx, hy, hz = ix * pr, iy * qr, iz * rr + h_r
    cx = qr * hz - rr * hy
    cy = rr * hx - pr * hz
    cz = pr * hy - qr * hx
    return (
        vx,
        vy,
        vz,
        (R[0][2] * U1 + dfx) / m,
        (R[1][2] * U1 + dfy) / m,
        (R[2][2] * U1 + dfz) / m - p.gravity,
        0.5 * (-qx * pr - qy * qr - qz * rr),
        0.5 * (qw * pr + qy * rr - qz * qr),
        0.5 * (qw * qr - qx * rr + qz * pr),
        0.5 * (qw * rr + qx * qr - qy * pr),
        (U2 - cx) / ix,
        (U3 - cy) / iy,
        (U4 - cz) / iz,
    )
