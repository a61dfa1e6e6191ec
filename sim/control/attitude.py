"""The attitude loop A of eq. 15 (P, K_ap = 12) and the heading hold the paper leaves open.

Roll and pitch errors are taken per axis as in the paper; the heading error is wrapped to
[-pi, pi). The Euler-angle rates asked for are turned into body rates with the exact kinematics
(at small angles they are the same), then limited.
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.control_math import clamp
from sim.jit import Record, kernel
from sim.rotation import wrap_pi


@kernel
def attitude_control(
    att_sp: np.ndarray,
    att: np.ndarray,
    cr: float,
    cp: float,
    cg: Record,
    rate_sp: np.ndarray,
) -> None:
    """Write body-rate setpoints for Euler setpoint `att_sp` and estimate `att` (roll, pitch,
    yaw) [rad]; `cr`, `cp` are cos(roll) and cos(pitch), which the cascade takes once for
    this loop and the altitude's."""
    droll = cg.att_p * (att_sp[0] - att[0])
    dpitch = cg.att_p * (att_sp[1] - att[1])
    dyaw = cg.yaw_p * wrap_pi(att_sp[2] - att[2])
    sr, sp = math.sin(att[0]), math.sin(att[1])
    rmax = math.radians(cg.rate_max_deg)
    ymax = math.radians(cg.yaw_rate_max_deg)
    dyaw = clamp(dyaw, -ymax, ymax)
    rate_sp[0] = clamp(droll - sp * dyaw, -rmax, rmax)
    rate_sp[1] = clamp(cr * dpitch + sr * cp * dyaw, -rmax, rmax)
    rate_sp[2] = clamp(-sr * dpitch + cr * cp * dyaw, -ymax, ymax)
