"""The PID of eq. 15 in the paper's ideal form, K (1 + 1/(Ti s) + Td s), for the speed and
position loops.

The paper gives only the gains; a flying vehicle also needs a derivative filter (first order,
time constant Td/N), an output limit, a limit on the integral's contribution, and anti-windup
(conditional integration: the integral stops growing while the output is saturated in the
error's direction). The error's derivative is either differentiated numerically (`ref_rate`
NaN), or taken as `ref_rate` minus the measurement's derivative when the caller knows the
reference's rate: the position loop passes the trajectory's velocity feed-forward, or 0
without one, so that a position step does not kick the output, while the speed loop keeps the
paper's derivative of the error, whose reference (the position loop's output) is smooth. The
state is five floats, `PID_STATE_SIZE`, owned by the caller: [integral of the error,
previous measurement, previous error, filtered derivative, initialised flag].

`pid_update` is the compiled kernel the cascade calls; `PID` wraps it for tests and tools.
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.control_math import clamp
from sim.jit import kernel

PID_STATE_SIZE = 5
I_INTEGRAL, I_PREV_MEAS, I_PREV_ERR, I_DFILT, I_INIT = 0, 1, 2, 3, 4


@kernel
def pid_reset(st: np.ndarray) -> None:
    """Forget the integral and the derivative history."""
    st[:] = 0.0


@kernel
def pid_update(
    st: np.ndarray,
    kp: float,
    ti: float,
    td: float,
    n: float,
    i_max: float,
    out_max: float,
    ref: float,
    meas: float,
    ref_rate: float,
    dt: float,
) -> float:
    """One step for reference `ref`, measurement `meas` and the reference's rate `ref_rate`
    (NaN: differentiate the error); the output is limited to [-out_max, out_max]."""
    error = ref - meas
    if st[I_INIT] == 0.0:
        st[I_PREV_MEAS] = meas
        st[I_PREV_ERR] = error
        st[I_DFILT] = 0.0
        st[I_INIT] = 1.0
    if math.isfinite(ref_rate):
        rate = ref_rate - (meas - st[I_PREV_MEAS]) / dt
    else:
        rate = (error - st[I_PREV_ERR]) / dt
    st[I_PREV_MEAS] = meas
    st[I_PREV_ERR] = error
    if td > 0.0:
        a = dt / (td / n + dt)
        st[I_DFILT] += a * (rate - st[I_DFILT])
    else:
        st[I_DFILT] = 0.0
    p = kp * error
    d = kp * td * st[I_DFILT]
    ki = kp / ti
    unsat = p + ki * st[I_INTEGRAL] + d
    if abs(unsat) < out_max or error * unsat < 0.0:
        st[I_INTEGRAL] += error * dt
    if ki > 0.0:
        lim = i_max / ki
        st[I_INTEGRAL] = clamp(st[I_INTEGRAL], -lim, lim)
    return clamp(p + ki * st[I_INTEGRAL] + d, -out_max, out_max)


class PID:
    """A stand-alone PID in PX4's library shape: set_gains, update, reset, status."""

    def __init__(
        self,
        kp: float,
        ti: float,
        td: float,
        *,
        n: float = 10.0,
        i_max: float = np.inf,
        out_max: float = np.inf,
    ) -> None:
        self._state = np.zeros(PID_STATE_SIZE)
        self.set_gains(kp, ti, td, n=n, i_max=i_max, out_max=out_max)

    def set_gains(
        self,
        kp: float,
        ti: float,
        td: float,
        *,
        n: float = 10.0,
        i_max: float = np.inf,
        out_max: float = np.inf,
    ) -> None:
        """Gains K, Ti [s], Td [s], derivative filter N, integral and output limits."""
        self.kp, self.ti, self.td, self.n = float(kp), float(ti), float(td), float(n)
        self.i_max, self.out_max = float(i_max), float(out_max)

    def update(self, ref: float, meas: float, dt: float, ref_rate: float = math.nan) -> float:
        """The output for reference `ref` and measurement `meas` after `dt` seconds."""
        return pid_update(
            self._state,
            self.kp,
            self.ti,
            self.td,
            self.n,
            self.i_max,
            self.out_max,
            float(ref),
            float(meas),
            float(ref_rate),
            float(dt),
        )

    def reset(self) -> None:
        """Clear the integral and derivative state."""
        pid_reset(self._state)

    @property
    def integral(self) -> float:
        """The integral of the error so far [error unit x s]."""
        return float(self._state[I_INTEGRAL])
