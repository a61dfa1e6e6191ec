"""The speed loop S of eq. 15: horizontal speed error to attitude command, a PID per axis.

K_ps (1 + 1/(T_is s) + T_ds s) with K_ps 0.24 rad/(m/s), T_is 1.25 s, T_ds 0.31 s (Z-N). Its
output is the tilt of the thrust towards one world axis [rad, as a tangent], limited to the
tilt limit (the cascade adds the acceleration feed-forward a_ff / g and limits the norm).
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.pid import pid_update
from sim.jit import Record, kernel


@kernel
def speed_axis(
    st: np.ndarray,
    vel_sp: float,
    vel: float,
    cg: Record,
    tan_i_max: float,
    tan_tilt_max: float,
    dt: float,
) -> float:
    """Tilt [rad] towards one world axis for a speed setpoint and estimate [m/s] on it; the
    integral's limit and the output's are the tangents of `cg.vel_i_max_deg` and
    `cg.tilt_max_deg` (`sim.control.cascade.cascade_limits`)."""
    return pid_update(
        st,
        cg.vel_p,
        cg.vel_ti,
        cg.vel_td,
        cg.d_filter_n,
        tan_i_max,
        tan_tilt_max,
        vel_sp,
        vel,
        math.nan,
        dt,
    )
