"""The tables of a mission file other than its segments: vehicle, link and safety settings.

Declared like the vehicle's parameters (`common.param_schema`): every key typed, documented
and bounded, unknown keys refused with a suggestion.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.param_schema import param, validate
from groundstation.flight.fence import Geofence

__all__ = ["LinkSettings", "Safety", "VehicleSettings"]


@dataclass(frozen=True)
class VehicleSettings:
    """For the simulated vehicle only (the ground station starts it, or `groundstation sim`
    was started with the same values); a real vehicle ignores this table."""

    SECTION = "vehicle"

    seed: int = param(
        1, "1", "seed of the simulated vehicle's random streams", min=0, max=2**31 - 1
    )
    model: str = param(
        "full",
        "",
        "the full model or the identified one (eqs. 12, 14)",
        choices=("full", "reduced"),
    )
    wind: bool = param(True, "", "wind and gusts on")
    gps_noise: bool = param(True, "", "GPS noise and wander on")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class LinkSettings:
    """How the ground station talks to the vehicle during the flight."""

    SECTION = "link"

    setpoint_rate: float = param(
        50.0, "Hz", "setpoint stream rate (the paper: 50 Hz)", min=1, max=200
    )
    telemetry_rate: float = param(
        50.0, "Hz", "position and attitude telemetry asked for", min=1, max=200
    )
    rate_setpoints: bool = param(
        False,
        "",
        "also log the vehicle's body-rate setpoints (ATTITUDE_TARGET) at the telemetry "
        "rate, for identifying the rate loop",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Safety:
    """Limits the ground station enforces; crossing one aborts the flight (hold, then land)."""

    SECTION = "safety"

    geofence_radius: float = param(50.0, "m", "horizontal distance from home", gt=0, max=10000)
    geofence_height: float = param(15.0, "m", "height above home", gt=0, max=1000)
    max_speed: float = param(4.0, "m/s", "horizontal speed (reported) that aborts", gt=0, max=30)
    min_battery: float = param(0.3, "1", "charge needed to start", min=0, max=1)
    abort_hold: float = param(3.0, "s", "hold this long after an abort, then land", min=0, max=120)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def fence(self) -> Geofence:
        """The geofence these limits draw."""
        return Geofence(self.geofence_radius, self.geofence_height)
