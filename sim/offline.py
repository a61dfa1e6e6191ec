"""Flying a simulated vehicle without MAVLink: a setpoint function sampled at a fixed rate
(as the ground station streams it, 50 Hz by default) and the record of what happened.

For tests, calibration and benchmarks: `fly(vehicle, setpoint_fn, duration)` calls
`setpoint_fn(t)` every 1/rate s of simulated time, steps the vehicle in between and records
the reference, the estimate and the truth at the setpoint rate into a `FlightRecord`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.vehicle import DT, SimVehicle

__all__ = ["FlightRecord", "fly"]

SetpointFn = Callable[[float], np.ndarray]


@dataclass
class FlightRecord:
    """Samples at the setpoint rate; arrays of shape (n,) or (n, 3). World ENU, SI."""

    t: np.ndarray
    ref_pos: np.ndarray  # setpoint position (NaN where unset)
    ref_vel: np.ndarray
    est_pos: np.ndarray  # what the vehicle believes (what it reports on MAVLink)
    est_vel: np.ndarray
    est_euler: np.ndarray  # roll, pitch, yaw
    true_pos: np.ndarray
    true_vel: np.ndarray
    true_euler: np.ndarray
    att_sp: np.ndarray  # attitude setpoint in use
    thrust: np.ndarray  # U1 [N]
    landed: np.ndarray

    def after(self, t0: float, t1: float = np.inf) -> np.ndarray:
        """Boolean mask of the samples with t0 <= t < t1."""
        return (self.t >= t0) & (self.t < t1)


def fly(
    vehicle: SimVehicle, setpoint_fn: SetpointFn, duration: float, rate: float = 50.0
) -> FlightRecord:
    """Fly `duration` seconds from the vehicle's current time with setpoints at `rate` Hz."""
    every = max(1, int(round(1.0 / (rate * DT))))
    n = int(round(duration / (every * DT)))
    cols: dict[str, list] = {k: [] for k in FlightRecord.__dataclass_fields__}
    t0 = vehicle.time
    for i in range(n):
        t = t0 + i * every * DT
        sp = setpoint_fn(t)
        vehicle.set_setpoint(sp)
        vehicle.step(every)
        e = vehicle.estimate
        c = vehicle.controller
        tr = vehicle.truth()
        cols["t"].append(vehicle.time)
        cols["ref_pos"].append(sp[0]["pos"].copy())
        cols["ref_vel"].append(sp[0]["vel"].copy())
        cols["est_pos"].append(e["pos"].copy())
        cols["est_vel"].append(e["vel"].copy())
        cols["est_euler"].append(e["euler"].copy())
        cols["true_pos"].append(tr.pos_W)
        cols["true_vel"].append(tr.vel_W)
        cols["true_euler"].append(np.array(tr.euler))
        cols["att_sp"].append(c["att_sp"].copy())
        cols["thrust"].append(float(c["thrust"]))
        cols["landed"].append(bool(c["landed"]))
    return FlightRecord(**{k: np.array(v) for k, v in cols.items()})
