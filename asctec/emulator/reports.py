"""The packets the emulated LLP answers its polls with, each built from the vehicle's state
and what the LLP itself knows (`asctec.emulator.llp` gathers that): LL_STATUS, the IMU's
raw and calculated data, the R/C channels, the attitude loop's output, the GPS fix and the
waypoint flown. The scaling to counts is `asctec.units`'; the frame layouts are
`asctec.packets`'.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from asctec import units
from asctec.emulator.config import GPS_JUMP, LlpConfig
from asctec.packets import (
    ControllerOutput,
    CurrentWay,
    GpsData,
    GpsDataAdvanced,
    ImuCalcData,
    ImuRawData,
    LLStatus,
    RcData,
    Waypoint,
)
from autopilot.vehicle_backend import VehicleState
from common.frames import local_to_geodetic
from sim.jit import Record

__all__ = [
    "controller_output",
    "current_way",
    "gps_data",
    "gps_data_advanced",
    "imu_calc",
    "imu_raw",
    "ll_status",
    "rc_data",
]

Attitude = tuple[float, float, float]


def ll_status(s: VehicleState, motors: bool, landed: bool, flight_mode: int, up: int) -> LLStatus:
    """LL_STATUS: the battery, the motors as reported (`motors`), flying when they turn off
    the ground, the flight-mode bits, seconds since the motors started (`up`)."""
    return LLStatus(
        battery_voltage_1=round(s.battery.voltage * 1000),
        cpu_load=1000,
        compass_enabled=1,
        flying=int(motors and not landed),
        motors_on=int(motors),
        flight_mode=flight_mode,
        up_time=min(up, 32767),
    )


def imu_raw(s: VehicleState, sensors: Record, axes: units.Axes) -> ImuRawData:
    """IMU_RAWDATA: the gyros and accelerometers as sampled (the sensors' record), the
    pressure as a height."""
    gx, gy, gz = units.rates_to_llp(sensors["gyro"], axes)
    ax, ay, az = units.specific_force_to_llp(sensors["accel"], axes)
    return ImuRawData(
        pressure=round(s.baro_height * 1000),
        gyro_x=_i16(gy),
        gyro_y=_i16(gx),
        gyro_z=_i16(gz),
        acc_x=ax,
        acc_y=ay,
        acc_z=az,
    )


def imu_calc(
    s: VehicleState, seen: Attitude, config: LlpConfig, accel: np.ndarray, height_zero: float
) -> ImuCalcData:
    """IMU_CALCDATA: the attitude as the firmware sees it (`seen`) with the compass's offset,
    the rates with the flipped axis, the low-passed specific force `accel` [m/s^2, FLU],
    heights above `height_zero` [m]."""
    axes = config.axes
    r, p, y = seen
    # a compass offset: the heading (clockwise) reads more, the ENU yaw less
    y -= math.radians(config.heading_offset_deg)
    nick, roll, yaw = units.attitude_to_llp(r, p, y, axes)
    wn, wr, wy = units.rates_to_llp(np.array(config.flipped(*s.omega_flu)), axes)
    ax, ay, az = (round(v * config.acc_scale) for v in units.specific_force_to_llp(accel, axes))
    if config.acc_flip == "z":
        az = -az
    elif config.acc_flip == "xy":
        ax, ay = -ax, -ay
    return ImuCalcData(
        angle_nick=nick,
        angle_roll=roll,
        angle_yaw=yaw,
        angvel_nick=wn,
        angvel_roll=wr,
        angvel_yaw=wy,
        acc_x_calib=ax,
        acc_y_calib=ay,
        acc_z_calib=az,
        acc_x=ax,
        acc_y=ay,
        acc_z=az,
        acc_absolute_value=round(np.linalg.norm(accel) * units.ACC),
        mag_heading=yaw,
        height=round((s.pos_enu[2] - height_zero) * 1000),
        dheight=round(s.vel_enu[2] * 1000),
        dheight_reference=round(s.vel_enu[2] * 1000),
        height_reference=round((s.baro_height - height_zero) * 1000),
    )


def rc_data(config: LlpConfig, throttle: int) -> RcData:
    """RC_DATA: sticks centred, the pilot's `throttle`, the serial and flight-mode switches."""
    switch = 4095 if config.serial_switch else 0
    mode = 0 if config.flight_mode == "acc" else 4095
    sticks = (2047, 2047, throttle, 2047, switch, mode, 0, 0)
    return RcData(*sticks, *sticks, 1)


def rc_yaw_rate(config: LlpConfig) -> float:
    """The yaw rate [rad/s, ENU] the pilot's R/C yaw stick asks for (right: clockwise)."""
    return -math.radians(config.rc_yaw * units.K_STICK_YAW / 1000.0)


def controller_output(u: np.ndarray, thrust: float) -> ControllerOutput:
    """CONTROLLER_OUTPUT: the attitude loop's output `u` (roll, pitch, yaw; -1..1) and the
    collective `thrust` (a fraction of the maximum)."""
    return ControllerOutput(
        nick=round(100 + 100 * u[1]),
        roll=round(100 + 100 * u[0]),
        yaw=round(100 + 100 * u[2]),
        thrust=round(200 * min(1.0, thrust)),
    )


def gps_data(s: VehicleState, home: tuple[float, float, float], config: LlpConfig) -> GpsData:
    """GPS_DATA: the receiver's latest fix around `home`, lost or jumping as `config` says."""
    g = s.gps
    lat, lon, alt = local_to_geodetic(g.pos_enu, home)
    # the receiver's course over ground: it changes with the fix only, as on a receiver
    course = math.atan2(g.vel_enu[1], g.vel_enu[0])
    heading = units.attitude_to_llp(0.0, 0.0, course, "ned")[2]
    fix = g.fix_type >= 3 and config.gps_fault != "lost"
    if config.gps_fault == "jump":
        lat, lon, alt = local_to_geodetic(g.pos_enu + np.array([GPS_JUMP, 0.0, 0.0]), home)
    return GpsData(
        latitude=round(lat * 1e7),
        longitude=round(lon * 1e7),
        height=round(alt * 1000),
        speed_x=round(g.vel_enu[0] * 1000),
        speed_y=round(g.vel_enu[1] * 1000),
        heading=heading,
        horizontal_accuracy=round(g.hdop * 1000),
        vertical_accuracy=3000,
        speed_accuracy=300,
        num_sv=g.satellites,
        status=0x03 if fix else 0,
    )


def gps_data_advanced(
    gps: GpsData, s: VehicleState, home: tuple[float, float, float]
) -> GpsDataAdvanced:
    """GPS_DATA_ADVANCED: the fix `gps` and the LLP's best estimate (the vehicle's)."""
    lat, lon, _ = local_to_geodetic(s.pos_enu, home)
    return GpsDataAdvanced(
        **asdict(gps),
        latitude_best_estimate=round(lat * 1e7),
        longitude_best_estimate=round(lon * 1e7),
        speed_x_best_estimate=round(s.vel_enu[0] * 1000),
        speed_y_best_estimate=round(s.vel_enu[1] * 1000),
    )


def current_way(s: VehicleState, goto: np.ndarray | None, waypoint: Waypoint | None) -> CurrentWay:
    """CURRENT_WAY: the waypoint flown to (`goto`, world ENU; None: none), how far, reached."""
    if goto is None:
        return CurrentWay()
    d = float(np.linalg.norm(goto - s.pos_enu))
    wp = waypoint
    reached = wp is not None and d * 1000 <= wp.pos_acc
    return CurrentWay(
        properties=wp.properties if wp else 0,
        nr_of_wp=1,
        navigation_status=(0x01 if reached else 0) | (0x04 if d < 20 else 0),
        distance_to_wp=min(65535, round(d * 10)),
    )


def _i16(v: int) -> int:
    return max(-32768, min(32767, v))
