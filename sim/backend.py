"""The simulated Hummingbird as a `VehicleBackend`: the vehicle and its battery, advanced
only when its owner says so (the vehicle server's loop, or the emulated LLP's), and its
estimate reported as the endpoint's `VehicleState`; its true state too (`truth`, the
endpoint's ground truth).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.vehicle_backend import GpsReport, VehicleState
from sim.battery import Battery
from sim.control.cascade import CTRL_DTYPE
from sim.dynamics.rigid_body import ROTOR
from sim.estimator import EST_DTYPE
from sim.params import SimParams
from sim.vehicle import DT, SimVehicle, TrueState

__all__ = ["SimBackend"]


def _flat_fields(dtype: np.dtype) -> dict[str, slice | int]:
    """Where each field of an all-float64 record lies in its flat float64 view: a slice for
    an array field, an index for a scalar."""
    out: dict[str, slice | int] = {}
    for name, (sub, offset) in dtype.fields.items():  # type: ignore[union-attr, misc]
        if sub.base != np.float64 or offset % 8:
            raise TypeError(f"field {name} is not a float64 at a float64 offset")
        i, n = offset // 8, sub.itemsize // 8
        out[name] = slice(i, i + n) if sub.shape else i
    return out


_EST = _flat_fields(EST_DTYPE)
_CTRL = _flat_fields(CTRL_DTYPE)


class SimBackend:
    """The simulated Hummingbird behind the endpoint; it advances only when told to."""

    def __init__(self, vehicle: SimVehicle) -> None:
        self.vehicle = vehicle
        self.params = vehicle.params
        self.battery = Battery(self.params.battery)
        self._thrust_max = vehicle.thrust_max
        self._est = vehicle.est.view(np.float64)  # the records as flat floats (made once:
        self._ctrl = vehicle.ctrl.view(np.float64)  # a view of a record array costs 2 us)
        self._state: VehicleState | None = None
        """The last snapshot, while nothing it shows has changed (the endpoint asks for one
        at every wake-up; most come between two steps)."""

    @property
    def time(self) -> float:
        """Simulated seconds since boot."""
        return self.vehicle.time

    def advance(self, steps: int) -> None:
        """Step the vehicle and its battery by `steps` control steps."""
        if steps <= 0:
            return
        self._state = None
        v = self.vehicle
        v.step(steps)
        w = v.x[ROTOR : ROTOR + 4]
        thrusts = self.params.vehicle.k_thrust * w * w
        self.battery.step(steps * DT, thrusts, self.params.environment.air_density)

    def state(self) -> VehicleState:
        """The simulated vehicle's estimate, sensors and battery, as a snapshot (its arrays
        are copies: the snapshot does not change as the vehicle steps on)."""
        if self._state is None:
            self._state = self._snapshot()
        return self._state

    def _snapshot(self) -> VehicleState:
        # one flat copy of each record, its fields views into the copy: copying them as
        # records and reading their fields cost twice as much (50 snapshots a second)
        v = self.vehicle
        e, E = self._est.copy(), _EST
        c, C = self._ctrl.copy(), _CTRL
        s = v.sensors[0]
        sens = self.params.sensors
        pos = e[E["pos"]]
        if v.model == "reduced":  # no sensors: the identified model's outputs are measured
            gps = GpsReport(
                pos, e[E["vel"]], 3, sens.gps_satellites, sens.gps_hdop, v.step_index // 200
            )
        else:
            seq = int(s["gps_seq"])
            gps = GpsReport(
                s["gps_pos"].copy(),
                s["gps_vel"].copy(),
                3 if seq > 0 else 0,
                sens.gps_satellites,
                sens.gps_hdop,
                seq,
            )
        r, p, y = e[E["euler"]].tolist()
        return VehicleState(
            time=v.time,
            pos_enu=pos,
            vel_enu=e[E["vel"]],
            q_enu_flu=e[E["q"]],
            euler_enu=(r, p, y),
            omega_flu=e[E["omega"]],
            baro_height=float(s["baro_height"]),
            gps=gps,
            battery=self.battery.state(),
            armed=bool(c[C["armed"]]),
            landed=bool(c[C["landed"]]),
            estimator_ok=bool(e[E["initialized"]]) and math.isfinite(pos[0] + pos[1] + pos[2]),
            thrust=float(c[C["thrust"]]) / self._thrust_max,
            vel_sp_enu=c[C["vel_sp"]],
            att_sp_enu=tuple(c[C["att_sp"]].tolist()),
            rate_sp_flu=c[C["rate_sp"]],
        )

    def truth(self) -> TrueState:
        """The simulator's true state now (what HIL_STATE_QUATERNION reports)."""
        return self.vehicle.truth()

    def arm(self) -> None:
        """Start the motors."""
        self._state = None
        self.vehicle.arm()

    def disarm(self) -> None:
        """Stop the motors."""
        self._state = None
        self.vehicle.disarm()

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Pass a setpoint to the onboard cascade."""
        self.vehicle.set_setpoint(sp)

    def release(self) -> None:
        """No R/C pilot to hand over to (`rc_ok` is None): the commander never asks."""

    def take_release(self) -> str | None:
        """The simulated motors always start and the simulator never lets go."""
        return None

    def update_params(self, params: SimParams) -> None:
        """New gains, limits, commander settings take effect at the next step."""
        self._state = None
        self.params = params
        self.vehicle.update_params(params)
        self._thrust_max = self.vehicle.thrust_max
