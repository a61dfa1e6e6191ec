"""The rate loop R of eq. 15: body-rate error to rate command, P only (K_rp = 10).

Its output u is in the units of the rate subsystem C(s) = K_a / (tau_m s + 1) (eq. 11): the
low-level processor turns it into the angular acceleration K_a u (`sim.step`).
"""

from __future__ import annotations

import numpy as np

from sim.jit import Record, kernel


@kernel
def rate_control(rate_sp: np.ndarray, rate: np.ndarray, cg: Record, u: np.ndarray) -> None:
    """Write the rate commands (roll, pitch, yaw) for setpoint `rate_sp` and measured `rate`."""
    u[0] = cg.rate_p * (rate_sp[0] - rate[0])
    u[1] = cg.rate_p * (rate_sp[1] - rate[1])
    u[2] = cg.yaw_rate_p * (rate_sp[2] - rate[2])
