"""The position loop P of eq. 15: horizontal position error to speed setpoint, a PID per axis.

K_pp (1 + 1/(T_ip s) + T_dp s) with K_pp 0.7 1/s, T_ip 2.3 s, T_dp 0.28 s (Z-N). The cascade
adds the trajectory's velocity feed-forward (model notes: tracking a curve within 0.5 m needs
it) and limits the norm to the horizontal speed limit.
"""

from __future__ import annotations

import numpy as np

from sim.control.pid import pid_update
from sim.jit import Record, kernel


@kernel
def position_axis(
    st: np.ndarray, pos_sp: float, pos: float, vel_ref: float, cg: Record, dt: float
) -> float:
    """Speed setpoint [m/s] along one world axis for a position setpoint and estimate [m];
    `vel_ref` is the setpoint's rate [m/s] (0 if unknown)."""
    return pid_update(
        st,
        cg.pos_p,
        cg.pos_ti,
        cg.pos_td,
        cg.d_filter_n,
        cg.pos_i_max,
        cg.vel_xy_max,
        pos_sp,
        pos,
        vel_ref,
        dt,
    )
