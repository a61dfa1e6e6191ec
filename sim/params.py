"""The AscTec Hummingbird's physical, sensor and environment parameters, and the parameter file.

Defaults come from `docs/model.md` (RotorPy's `hummingbird_params`, RotorS' `hummingbird.xacro`,
the paper's Table I); the parameters the paper leaves open (drag, sensor latency) are calibrated
so that the simulated vehicle identifies like the paper's (Tables I and II), see
`docs/calibration.md`. A parameter file is TOML with one table per section:

    [vehicle]            # VehicleParams
    payload_mass = 0.2   # the paper's 200 g payload: one line
    [sensors]            # SensorParams
    [environment]        # EnvironmentParams
    [controller]         # sim.gains.ControllerGains
    [estimator]          # sim.gains.EstimatorGains
    [commander]          # sim.gains.CommanderParams (flight modes, failsafes)
    [battery]            # BatteryParams

Every key is optional; unknown keys and out-of-range values are errors that name the file,
the table and the key. Frames: world ENU (z up, origin at the take-off point), body FLU.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from common.param_schema import ParamError, from_table, param, read_toml, to_table, validate
from sim.gains import CommanderParams, ControllerGains, EstimatorGains

__all__ = ["BatteryParams", "EnvironmentParams", "SensorParams", "SimParams", "VehicleParams"]

ROTORPY = "RotorPy hummingbird_params"
ROTORS = "RotorS hummingbird.xacro"


@dataclass(frozen=True)
class VehicleParams:
    """Airframe, rotors and motors of the Hummingbird ('+' configuration, eq. 2 numbering).

    Rotor i sits on the arm at: 1 (0, -L), 2 (-L, 0), 3 (0, +L), 4 (+L, 0) in body FLU, so that
    U2 = (F3 - F1) L is the roll torque, U3 = (F2 - F4) L the pitch torque and rotors 1 and 3
    give a positive yaw moment (U4 = M1 + M3 - M2 - M4).
    """

    SECTION = "vehicle"

    mass: float = param(
        0.500, "kg", "airframe mass with battery", gt=0, max=10, source=ROTORPY + "; paper: 500 g"
    )
    payload_mass: float = param(
        0.0,
        "kg",
        "payload at the centre of mass (paper: up to 0.2)",
        min=0,
        max=1.0,
        source="paper Sec. II",
    )
    ixx: float = param(3.65e-3, "kg m^2", "inertia about body x", gt=0, max=1, source=ROTORPY)
    iyy: float = param(3.68e-3, "kg m^2", "inertia about body y", gt=0, max=1, source=ROTORPY)
    izz: float = param(7.03e-3, "kg m^2", "inertia about body z", gt=0, max=1, source=ROTORPY)
    arm_length: float = param(
        0.17, "m", "centre to rotor axis, L of eq. 2", gt=0, max=2, source=ROTORPY + ", " + ROTORS
    )
    k_thrust: float = param(
        5.57e-6, "N/(rad/s)^2", "rotor thrust T = k w^2 (eq. 6)", gt=0, max=1e-3, source=ROTORPY
    )
    k_moment: float = param(
        1.36e-7, "N m/(rad/s)^2", "rotor drag moment M = k w^2", gt=0, max=1e-4, source=ROTORPY
    )
    rotor_inertia: float = param(
        3.0e-5,
        "kg m^2",
        "rotor and motor bell inertia (gyroscopic torque)",
        min=0,
        max=1e-2,
        source="estimate: 8 in. propeller",
    )
    motor_tau: float = param(
        0.001,
        "s",
        "motor time constant (eq. 5 reduced to first order)",
        gt=0,
        max=1,
        source="paper Table I tau_m (RotorPy: 0.005)",
    )
    rotor_speed_idle: float = param(
        110.0,
        "rad/s",
        "rotor speed when armed at zero thrust",
        min=0,
        max=5000,
        source="chosen: AscTec idle ~1050 rpm",
    )
    rotor_speed_max: float = param(
        838.0, "rad/s", "rotor speed limit", gt=0, max=5000, source=ROTORS
    )
    drag_coefficient: float = param(
        1.0, "1", "C_D of eq. 8", min=0, max=5, source="calibrated, docs/calibration.md"
    )
    area_top: float = param(
        0.045,
        "m^2",
        "S_t of eq. 9: planar area seen from above",
        min=0,
        max=5,
        source="estimate from the 50 cm frame, calibrated",
    )
    area_side: float = param(
        0.02,
        "m^2",
        "S_s of eq. 9: planar area seen from the side",
        min=0,
        max=5,
        source="estimate from the 8 cm height, calibrated",
    )
    rotor_drag: float = param(
        2.2e-4,
        "N/((rad/s)(m/s))",
        "linear rotor drag per rotor (blade flapping, Mahony et al. 2012), in the rotor plane",
        min=0,
        max=1e-2,
        source="calibrated to Table II from RotorPy's k_d 1.19e-4, docs/calibration.md",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.rotor_speed_idle >= self.rotor_speed_max:
            raise ParamError(
                f"vehicle.rotor_speed_idle = {self.rotor_speed_idle!r}: must be "
                f"below rotor_speed_max ({self.rotor_speed_max:g} rad/s)"
            )
        hover = (self.mass + self.payload_mass) * 9.81 / 4
        if self.k_thrust * self.rotor_speed_max**2 <= hover:
            raise ParamError(
                "vehicle.rotor_speed_max: the rotors cannot lift "
                f"{self.mass + self.payload_mass:g} kg (k_thrust * w_max^2 "
                f"= {self.k_thrust * self.rotor_speed_max**2:.3g} N per rotor)"
            )

    @property
    def total_mass(self) -> float:
        """Airframe plus payload [kg]."""
        return self.mass + self.payload_mass


@dataclass(frozen=True)
class SensorParams:
    """IMU, barometer, magnetometer and GPS: rates, noise and latency, each with an off switch.

    Standard deviations are per sample. With a stream's noise off its sensor is exact
    (but keeps its rate and latency).
    """

    SECTION = "sensors"

    imu_noise: bool = param(True, "", "gyro and accelerometer noise and bias on")
    gyro_noise_std: float = param(
        0.004,
        "rad/s",
        "gyro white noise",
        min=0,
        max=1,
        source="MEMS: 0.01 deg/s/sqrt(Hz) at 1 kHz",
    )
    gyro_bias_std: float = param(
        0.005, "rad/s", "gyro turn-on bias (per axis, constant)", min=0, max=1, source="chosen"
    )
    accel_noise_std: float = param(
        0.05, "m/s^2", "accelerometer white noise", min=0, max=10, source="MEMS typical"
    )
    accel_bias_std: float = param(
        0.03, "m/s^2", "accelerometer turn-on bias", min=0, max=5, source="chosen"
    )
    baro_noise: bool = param(True, "", "barometer noise and drift on")
    baro_rate: float = param(50.0, "Hz", "barometer sample rate", gt=0, max=1000, source="chosen")
    baro_noise_std: float = param(
        0.08, "m", "barometer height white noise", min=0, max=10, source="chosen"
    )
    baro_drift_std: float = param(
        0.05, "m", "barometer slow drift (Gauss-Markov) std", min=0, max=10, source="chosen"
    )
    baro_drift_tau: float = param(60.0, "s", "barometer drift correlation time", gt=0, max=1e5)
    baro_latency: float = param(0.02, "s", "barometer latency", min=0, max=1.0, source="chosen")
    mag_noise: bool = param(True, "", "magnetometer noise on")
    mag_rate: float = param(50.0, "Hz", "magnetometer sample rate", gt=0, max=1000)
    mag_noise_std: float = param(0.01, "1", "noise on the unit field vector", min=0, max=1)
    gps_noise: bool = param(True, "", "GPS noise and slow position error on")
    gps_rate: float = param(
        5.0, "Hz", "GPS fix rate", gt=0, max=100, source="issue: realistic rate 5 Hz"
    )
    gps_latency: float = param(
        0.40,
        "s",
        "GPS position and velocity latency; with the "
        "estimator this is where the delay L of eq. 13 lives",
        min=0,
        max=2.0,
        source="calibrated to Table II L, docs/calibration.md",
    )
    gps_pos_noise_std: float = param(
        0.05, "m", "GPS horizontal position white noise", min=0, max=50
    )
    gps_alt_noise_std: float = param(0.15, "m", "GPS altitude white noise", min=0, max=50)
    gps_vel_noise_std: float = param(0.05, "m/s", "GPS velocity white noise", min=0, max=10)
    gps_drift_std: float = param(
        0.1,
        "m",
        "GPS slow horizontal position error (Gauss-Markov)",
        min=0,
        max=50,
        source="chosen",
    )
    gps_drift_tau: float = param(120.0, "s", "GPS slow error correlation time", gt=0, max=1e5)
    gps_satellites: int = param(10, "1", "satellites reported", min=0, max=50)
    gps_hdop: float = param(0.9, "1", "horizontal dilution of precision reported", gt=0, max=50)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class EnvironmentParams:
    """Gravity, air, Earth's magnetic field and wind (steady plus Gauss-Markov gusts)."""

    SECTION = "environment"

    gravity: float = param(9.81, "m/s^2", "local gravity g", gt=0, max=20)
    air_density: float = param(1.225, "kg/m^3", "air density rho", min=0, max=5)
    mag_inclination_deg: float = param(
        45.0,
        "deg",
        "magnetic field dip below horizontal",
        min=-90,
        max=90,
        source="Shanghai ~46 deg",
    )
    mag_declination_deg: float = param(
        -5.0,
        "deg",
        "magnetic north east of true north",
        min=-180,
        max=180,
        source="Shanghai ~-5 deg",
    )
    wind: bool = param(True, "", "wind on (steady plus gusts)")
    wind_mean: tuple[float, float, float] = param(
        (1.0, 0.5, 0.0), "m/s", "steady wind velocity, world ENU", min=-50, max=50
    )
    gust_std: float = param(
        0.3,
        "m/s",
        "gust standard deviation per axis (horizontal)",
        min=0,
        max=30,
        source="chosen: light breeze",
    )
    gust_tau: float = param(3.0, "s", "gust correlation time", gt=0, max=1e4)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class BatteryParams:
    """The flight battery: a 3-cell LiPo (the Hummingbird's stock 2100 mAh pack)."""

    SECTION = "battery"

    capacity: float = param(
        2100.0, "mAh", "charge when full", gt=0, max=100000, source="AscTec stock pack"
    )
    cells: int = param(3, "1", "cells in series", min=1, max=12, source="AscTec stock pack")
    initial_charge: float = param(1.0, "1", "state of charge at start", min=0, max=1)
    internal_resistance: float = param(
        0.03, "ohm", "pack resistance (voltage sag)", min=0, max=1, source="typical 2 Ah LiPo"
    )
    rotor_area: float = param(
        0.0314,
        "m^2",
        "disk area of one rotor (8 in. propeller)",
        gt=0,
        max=1,
        source="RotorS rotor radius 0.10 m",
    )
    efficiency: float = param(
        0.35,
        "1",
        "induced power / electrical power (figure of merit times motor and controller efficiency)",
        gt=0,
        max=1,
        source="chosen: ~6 A at hover, ~20 min of flight",
    )
    electronics_current: float = param(0.5, "A", "autopilot, GPS and radio", min=0, max=20)

    def __post_init__(self) -> None:
        validate(self)


_SECTIONS: dict[str, type] = {
    "vehicle": VehicleParams,
    "sensors": SensorParams,
    "environment": EnvironmentParams,
    "controller": ControllerGains,
    "estimator": EstimatorGains,
    "commander": CommanderParams,
    "battery": BatteryParams,
}


@dataclass(frozen=True)
class SimParams:
    """Everything a simulated vehicle is built from, as one value (one parameter file)."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    controller: ControllerGains = field(default_factory=ControllerGains)
    estimator: EstimatorGains = field(default_factory=EstimatorGains)
    commander: CommanderParams = field(default_factory=CommanderParams)
    battery: BatteryParams = field(default_factory=BatteryParams)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], origin: str = "<parameters>") -> SimParams:
        """Build from a parsed TOML document; `origin` (the file name) prefixes every error."""
        parts: dict[str, Any] = {}
        for key, table in data.items():
            if key not in _SECTIONS:
                names = ", ".join(f"[{s}]" for s in _SECTIONS)
                raise ParamError(f"{origin}: unknown table [{key}] (expected one of {names})")
            if not isinstance(table, dict):
                raise ParamError(f"{origin}: '{key}' must be a table ([{key}])")
            parts[key] = from_table(_SECTIONS[key], table, f"{origin}: [{key}]")
        return cls(**parts)

    @classmethod
    def load(cls, path: str | Path) -> SimParams:
        """Read a parameter file; every problem is a one-line `ParamError` naming file and key."""
        return cls.from_mapping(read_toml(path), str(path))

    def to_mapping(self) -> dict[str, dict[str, Any]]:
        """The parameter file's content (every value, defaults included)."""
        return {name: to_table(getattr(self, name)) for name in _SECTIONS}

    def save(self, path: str | Path) -> None:
        """Write a complete parameter file that `load` reads back to an equal value."""
        Path(path).write_text(tomli_w.dumps(self.to_mapping()), encoding="utf-8")

    def replace(self, **sections: Any) -> SimParams:
        """A copy with whole sections replaced, e.g. `p.replace(vehicle=...)`."""
        return dataclasses.replace(self, **sections)
