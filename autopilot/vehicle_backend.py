"""The seam between the PX4-compatible endpoint and the vehicle behind it: what the
endpoint needs from a vehicle (`VehicleBackend`) and what a vehicle reports (`VehicleState`).

The endpoint (`autopilot.endpoint`) speaks MAVLink and runs the commander; a backend is the
vehicle: the simulated Hummingbird (`sim.backend.SimBackend`) or the Hummingbird bridge's
serial link to a real one (`bridge.backend.BridgeBackend`). A backend reports a
`VehicleState` in the model's frames (world ENU, body FLU, SI) and takes arm/disarm and
`sim.setpoint` records. A vehicle with an R/C safety pilot (the real one) can let go
(`take_release`): the endpoint then disarms without touching the motors, and a new arm is
needed before it commands again. A simulated vehicle also knows its true state
(`GroundTruth`), which the endpoint streams as PX4 SITL does its ground truth; a real one does
not.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from sim.battery import BatteryState
from sim.params import SimParams

if TYPE_CHECKING:
    from sim.vehicle import TrueState

__all__ = ["GpsReport", "GroundTruth", "VehicleBackend", "VehicleState"]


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
    position_ok: bool = True  # the horizontal estimate is fresh and trusted (a good fix)
    vehicle_problem: str | None = None  # why the vehicle itself may not be armed now
    rc_ok: bool | None = None  # the R/C link and its safety pilot (None: no R/C at all)
    sensor_faults: int = 0  # SYS_STATUS sensor bits the vehicle itself says are failing
    pilot: bool = False  # the R/C pilot flies it (motors the endpoint did not start)
    rate_sp_flu: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """The body-rate setpoint the rate loop is given [rad/s] (NaN: not known)."""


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

    def release(self) -> None:
        """Hand the vehicle to its R/C pilot: hands off, the motors untouched."""

    def take_release(self) -> str | None:
        """Why the vehicle let go since last asked (an arm that came to nothing, or
        control handed to the R/C), once; None if it did not."""


@runtime_checkable
class GroundTruth(Protocol):
    """A vehicle that knows its true state: a simulated one (the real one has its estimate
    only)."""

    def truth(self) -> TrueState:
        """The true state now (world ENU, body FLU, SI)."""
