"""Rotors: the '+' mixer of eq. 2 inverted with saturation priorities, and rotor forces.

Rotor i gives thrust F_i = k_T w_i^2 and drag moment M_i = k_M w_i^2 (eq. 6). The mixer turns
a collective thrust U1 [N] and body torques (U2 roll, U3 pitch, U4 yaw) [N m] into rotor speed
commands. When a command cannot be met, roll and pitch keep priority over collective thrust,
and yaw gets what is left (a vehicle that keeps its attitude can still recover its height).
The motors' own first-order lag (eq. 5 reduced) is solved exactly by `sim.dynamics.integrate`.
Called by the 1 kHz loop (`sim.step`).
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import Record, inline_kernel, kernel


@kernel
def mix(
    U1: float, tau_x: float, tau_y: float, tau_z: float, vp: Record, rotor_cmd: np.ndarray
) -> None:
    """Write rotor speed commands [rad/s] for thrust `U1` and body torques into `rotor_cmd`."""
    f_min = vp.k_thrust * vp.rotor_speed_idle**2
    f_max = vp.k_thrust * vp.rotor_speed_max**2
    L = vp.arm_length
    c = vp.k_moment / vp.k_thrust
    U1 = min(4.0 * f_max, max(4.0 * f_min, U1))
    # roll and pitch first: F1, F3 carry roll, F2, F4 pitch (eq. 2)
    h = 0.25 * U1
    d13 = 0.5 * tau_x / L
    d24 = 0.5 * tau_y / L
    spread = 2.0 * max(abs(d13), abs(d24))
    if spread > f_max - f_min:
        scale = (f_max - f_min) / spread
        d13 *= scale
        d24 *= scale
    f1, f3 = h - d13, h + d13
    f2, f4 = h + d24, h - d24
    hi = max(f1, f2, f3, f4)
    lo = min(f1, f2, f3, f4)
    shift = 0.0
    if hi > f_max:
        shift = f_max - hi
    elif lo < f_min:
        shift = f_min - lo
    f1 += shift
    f2 += shift
    f3 += shift
    f4 += shift
    # yaw from the remaining headroom: +y on rotors 1, 3 and -y on rotors 2, 4
    y = 0.25 * tau_z / c
    up = min(f_max - f1, f_max - f3, f2 - f_min, f4 - f_min)
    down = min(f1 - f_min, f3 - f_min, f_max - f2, f_max - f4)
    y = min(max(0.0, up), max(-max(0.0, down), y))
    rotor_cmd[0] = math.sqrt(max(0.0, f1 + y) / vp.k_thrust)
    rotor_cmd[1] = math.sqrt(max(0.0, f2 - y) / vp.k_thrust)
    rotor_cmd[2] = math.sqrt(max(0.0, f3 + y) / vp.k_thrust)
    rotor_cmd[3] = math.sqrt(max(0.0, f4 - y) / vp.k_thrust)


@inline_kernel
def rotor_wrench(
    w: np.ndarray | tuple[float, float, float, float], vp: Record
) -> tuple[float, float, float, float]:
    """(U1, U2, U3, U4) of eq. 2 for rotor speeds `w` [rad/s] (an array or a 4-tuple)."""
    return rotor_wrench_sq((w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]), vp)


@inline_kernel
def rotor_wrench_sq(
    sq: tuple[float, float, float, float], vp: Record
) -> tuple[float, float, float, float]:
    """(U1, U2, U3, U4) of eq. 2 for the squares of the rotor speeds `sq` [rad^2/s^2]."""
    s1, s2, s3, s4 = sq
    U1 = vp.k_thrust * (s1 + s2 + s3 + s4)
    U2 = vp.k_thrust * vp.arm_length * (s3 - s1)
    U3 = vp.k_thrust * vp.arm_length * (s2 - s4)
    U4 = vp.k_moment * (s1 + s3 - s2 - s4)
    return U1, U2, U3, U4
