"""The simulator's compiled kernels the bridge calls, made ready before it commands.

numba compiles a kernel the first time it is called with new argument types, or loads it
from its disk cache (`sim.jit`); the cache is cold after every install or change of a
kernel. Compiled in the first commanded cycle, the cascade would stall the serial loop for
1.5-2 s right after the motors start, and the watchdog would let go to the R/C with the
motors running on the ground. So the bridge calls each kernel its cycle can call once, on
throwaway copies of the records it flies with (the same types), before it opens the serial
port (`BridgeServer`), and may not arm until that is done.
"""

from __future__ import annotations

import time

from asctec import units
from bridge.estimator import BridgeEstimator
from bridge.outer_loops import OuterLoops
from sim.params import SimParams
from sim.rotation import quat_from_euler, rot_from_quat
from sim.setpoint import attitude_setpoint, local_setpoint, rates_setpoint

__all__ = ["kernels_ready", "prepare_kernels"]

_prepared: list[float] = []
"""The seconds each `prepare_kernels` in this process took."""


def kernels_ready() -> bool:
    """`prepare_kernels` has run in this process."""
    return bool(_prepared)


def prepare_kernels(params: SimParams, axes: units.Axes) -> float:
    """Compile (or load) every kernel the bridge's cycle calls; the seconds it took."""
    started = time.perf_counter()
    loops = OuterLoops(params, axes, None)
    estimator = BridgeEstimator(axes, params.estimator)
    rot_from_quat(quat_from_euler(0.0, 0.0, 0.0))  # the estimator's, on each IMU sample
    loops.start(0.0, 0.0, landed=True)
    for sp in (
        local_setpoint(pos=(0.0, 0.0, 1.0), yaw=0.0),
        attitude_setpoint((1.0, 0.0, 0.0, 0.0), 0.5),
        rates_setpoint((0.0, 0.0, 0.0), 0.5),  # the rates integrated into an attitude
    ):
        loops.set_setpoint(sp)
        loops.step(estimator, 0.0, 0.025)
        loops.command(0.0, loops.thrust_counts(), 0.025)
    _prepared.append(time.perf_counter() - started)
    return _prepared[-1]
