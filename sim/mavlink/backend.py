"""What the PX4-compatible endpoint needs from a vehicle, wherever its state comes from.

The endpoint (`sim.mavlink.endpoint`) speaks MAVLink and runs the commander; a backend is the
vehicle behind it: the simulated Hummingbird (`SimBackend`, here) or the Hummingbird bridge's
serial link to a real one (`groundstation.bridge`). A backend reports a `VehicleState` in the
model's frames (world ENU, body FLU, SI) and takes arm/disarm and `sim.setpoint` records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.battery import Battery, BatteryState
from sim.dynamics.rigid_body import ROTOR
from sim.params import SimParams
from sim.vehicle import DT, SimVehicle

__all__ = ["GpsReport", "SimBackend", "VehicleBackend", "VehicleState"]


@dataclass(frozen=True)
class GpsReport:
    """The receiver's latest fix (world ENU relative to the local origin)."""

    pos_enu: np.ndarray
    vel_enu: np.ndarray
    fix_type: int  # MAVLink GPS_FIX_TYPE: 3 = 3D
    satellites: int
    hdop: float
    samples: int  # fixes so far (changes with every new fix)


@dataclass(slots=True)
class VehicleState:
    """One snapshot of a vehicle as its own estimator sees it (world ENU, body FLU, SI)."""

    time: float  # [s] since the vehicle booted
    pos_enu: np.ndarray
    vel_enu: np.ndarray
    q_enu_flu: np.ndarray
    euler_enu: tuple[float, float, float]
    omega_flu: np.ndarray
    baro_height: float  # barometric height above the take-off point [m]
    gps: GpsReport
    battery: BatteryState
    armed: bool
    landed: bool
    estimator_ok: bool
    thrust: float  # collective thrust, fraction of the maximum
    vel_sp_enu: np.ndarray  # speed setpoint the controllers use (NaN where unused)
    att_sp_enu: tuple[float, float, float]
    link_errors: int = 0  # errors on the link to the vehicle itself (the bridge's serial)


class VehicleBackend(Protocol):
    """A vehicle the endpoint can fly."""

    params: SimParams

    def state(self) -> VehicleState:
        """The current state."""

    def arm(self) -> None:
        """Start the motors."""

    def disarm(self) -> None:
        """Stop the motors (in the air, a kill)."""

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Fly to a `sim.setpoint` record from now on."""

    def update_params(self, params: SimParams) -> None:
        """Take new parameters in flight."""

    def take_refusal(self) -> str | None:
        """Why the last arm request came to nothing (reported once), or None."""


class SimBackend:
    """The simulated Hummingbird behind the endpoint; it advances only when told to."""

    def __init__(self, vehicle: SimVehicle) -> None:
        self.vehicle = vehicle
        self.params = vehicle.params
        self.battery = Battery(self.params.battery)
        self._thrust_max = vehicle.thrust_max

    @property
    def time(self) -> float:
        """Simulated seconds since boot."""
        return self.vehicle.time

    def advance(self, steps: int) -> None:
        """Step the vehicle and its battery by `steps` control steps."""
        if steps <= 0:
            return
        v = self.vehicle
        v.step(steps)
        w = v.x[ROTOR : ROTOR + 4]
        thrusts = self.params.vehicle.k_thrust * w * w
        self.battery.step(steps * DT, thrusts, self.params.environment.air_density)

    def state(self) -> VehicleState:
        """The simulated vehicle's estimate, sensors and battery, as a snapshot (its arrays
        are copies: the snapshot does not change as the vehicle steps on)."""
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
        )

    def arm(self) -> None:
        """Start the motors."""
        self.vehicle.arm()

    def disarm(self) -> None:
        """Stop the motors."""
        self.vehicle.disarm()

    def set_setpoint(self, sp: np.ndarray) -> None:
        """Pass a setpoint to the onboard cascade."""
        self.vehicle.set_setpoint(sp)

    def take_refusal(self) -> str | None:
        """The simulated motors always start."""
        return None

    def update_params(self, params: SimParams) -> None:
        """New gains, limits, commander settings take effect at the next step."""
        self.params = params
        self.vehicle.update_params(params)
        self._thrust_max = self.vehicle.thrust_max
