"""The simulated Hummingbird as a `VehicleBackend`: the vehicle and its battery, advanced
only when its owner says so (the vehicle server's loop, or the emulated LLP's), and its
estimate reported as the endpoint's `VehicleState`.
"""

from __future__ import annotations

import math

import numpy as np

from sim.battery import Battery
from sim.dynamics.rigid_body import ROTOR
from sim.mavlink.vehicle_backend import GpsReport, VehicleState
from sim.params import SimParams
from sim.vehicle import DT, SimVehicle

__all__ = ["SimBackend"]


class SimBackend:
    """The simulated Hummingbird behind the endpoint; it advances only when told to."""

    def __init__(self, vehicle: SimVehicle) -> None:
        self.vehicle = vehicle
        self.params = vehicle.params
        self.battery = Battery(self.params.battery)
        self._thrust_max = vehicle.thrust_max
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
        v = self.vehicle
        e = v.est[0].copy()
        c = v.ctrl[0].copy()
        s = v.sensors[0]
        sens = self.params.sensors
        if v.model == "reduced":  # no sensors: the identified model's outputs are measured
            gps = GpsReport(
                e["pos"], e["vel"], 3, sens.gps_satellites, sens.gps_hdop, v.step_index // 200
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
        pos = e["pos"]
        r, p, y = e["euler"]
        return VehicleState(
            time=v.time,
            pos_enu=pos,
            vel_enu=e["vel"],
            q_enu_flu=e["q"],
            euler_enu=(float(r), float(p), float(y)),
            omega_flu=e["omega"],
            baro_height=float(s["baro_height"]),
            gps=gps,
            battery=self.battery.state(),
            armed=bool(c["armed"]),
            landed=bool(c["landed"]),
            estimator_ok=bool(e["initialized"]) and math.isfinite(pos[0] + pos[1] + pos[2]),
            thrust=float(c["thrust"]) / self._thrust_max,
            vel_sp_enu=c["vel_sp"],
            att_sp_enu=tuple(c["att_sp"].tolist()),
            rate_sp_flu=c["rate_sp"],
        )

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
