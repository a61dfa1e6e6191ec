"""Aerodynamic forces on the airframe and the wind that drives them.

Translational drag after eqs. 8-10: D = 1/2 C_D rho |v_a|^2 S, against the airspeed v_a, with the
effective area S = S_t sin(alpha) + S_s cos(alpha), alpha being the angle between the airflow and
the rotor plane (so a level vehicle in horizontal flow shows its side area, and tilting it shows
more of its top). Added to it, linear rotor drag in the rotor plane (-k_d sum(w_i) v_a, blade
flapping and induced drag, Mahony, Kumar & Corke 2012, the paper's ref. [9]); the paper's
quadratic term alone cannot give Table II's first-order speed response at small speeds.

Wind: a steady vector plus first-order Gauss-Markov gusts, discretised exactly.
Called by `sim.dynamics.rigid_body` (drag) and the 1 kHz loop in `sim.step` (wind).
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import Record, inline_kernel, kernel


@inline_kernel
def drag_force_W(
    vx: float,
    vy: float,
    vz: float,
    R_WB: np.ndarray | tuple[tuple[float, float, float], ...],
    rotor_speed_sum: float,
    vp: Record,
    air_density: float,
) -> tuple[float, float, float]:
    """Total drag force in the world frame [N] for airspeed (vx, vy, vz) (vehicle minus wind,
    world frame); `R_WB[i][j]` a 3x3 array or `sim.rotation.rot_rows`' tuples."""
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    # sin(alpha): component of the flow direction along the body z axis (rotor-plane normal),
    # any in still air (the drag is zero). No branches, no calls (`max` is one): the loop
    # over a tile's vehicles vectorizes.
    flow = abs(vx * R_WB[0][2] + vy * R_WB[1][2] + vz * R_WB[2][2])
    sin_a = flow / (speed if speed > 1e-9 else 1e-9)
    cos2_a = 1.0 - sin_a * sin_a
    cos_a = math.sqrt(cos2_a if cos2_a > 0.0 else 0.0)
    area = vp.area_top * sin_a + vp.area_side * cos_a
    k = 0.5 * vp.drag_coefficient * air_density * area * speed
    fx, fy, fz = -k * vx, -k * vy, -k * vz
    # rotor drag acts on the airspeed's components in the rotor plane (body x and y)
    vbx = R_WB[0][0] * vx + R_WB[1][0] * vy + R_WB[2][0] * vz
    vby = R_WB[0][1] * vx + R_WB[1][1] * vy + R_WB[2][1] * vz
    c = -vp.rotor_drag * rotor_speed_sum
    fx += c * (R_WB[0][0] * vbx + R_WB[0][1] * vby)
    fy += c * (R_WB[1][0] * vbx + R_WB[1][1] * vby)
    fz += c * (R_WB[2][0] * vbx + R_WB[2][1] * vby)
    return fx, fy, fz


@kernel
def gust_decay(env: Record, dt: float) -> tuple[float, float]:
    """The gusts' exact Gauss-Markov update over `dt`: (the decay a, the noise's weight
    sqrt(1 - a^2)). Taken once per call of the 1 kHz loop, not at every step."""
    a = math.exp(-dt / env.gust_tau)
    return a, math.sqrt(1.0 - a * a)


@inline_kernel
def wind_step(
    gust_W: np.ndarray,
    env: Record,
    noise: np.ndarray,
    decay: tuple[float, float],
    wind_W: np.ndarray,
) -> None:
    """Advance the gusts by one step (`decay` its `gust_decay`) and write the wind into
    `wind_W`.

    `noise` holds three standard normal draws. Vertical gusts are half the horizontal ones.
    """
    if env.wind == 0.0:
        wind_W[:] = 0.0
        gust_W[:] = 0.0
        return
    a, b = decay
    for i in range(3):
        std = env.gust_std if i < 2 else 0.5 * env.gust_std
        gust_W[i] = a * gust_W[i] + std * b * noise[i]
        wind_W[i] = env.wind_mean[i] + gust_W[i]
