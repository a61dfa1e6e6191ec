"""SYS_STATUS behind the bridge: the real Hummingbird's sensors as its LLP reports them.

GIVEN the bridge on the modelled serial line to an emulated LLP, WHEN the LLP's flightMode
sets an error bit or its IMU_CALCDATA stops, THEN SYS_STATUS says which sensors fail, as
PX4 does (present, enabled, unhealthy), and the pre-arm bit's health clears
(docs/px4-compat.md, "SYS_STATUS")."""

from __future__ import annotations

import pytest

from bridge.llp_mode import sensor_faults
from common.mavlink.dialect import mavlink

M = mavlink
GYRO, ACCEL, MAG, BARO = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    M.MAV_SYS_STATUS_SENSOR_3D_MAG,
    M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
)
RC, BATTERY = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER, M.MAV_SYS_STATUS_SENSOR_BATTERY
PREARM, GEOFENCE = M.MAV_SYS_STATUS_PREARM_CHECK, M.MAV_SYS_STATUS_GEOFENCE


def bits(m, bit: int) -> tuple[bool, bool, bool]:
    return (
        m.onboard_control_sensors_present & bit == bit,
        m.onboard_control_sensors_enabled & bit == bit,
        m.onboard_control_sensors_health & bit == bit,
    )


@pytest.mark.parametrize(
    ("error", "failing"),
    [
        (0x10, MAG),  # compass failure
        (0x4000, MAG),  # magnetic field strength
        (0x8000, MAG),  # magnetic inclination
        (0x200, GYRO),
        (0x400, ACCEL),
        (0x100, GYRO | ACCEL),  # calibration error
        (0x800, GYRO | ACCEL | BARO),  # ADC start-up error: the analog sensors
        (0x20 | 0x40 | 0x01, 0),  # acc mode, serial enabled and active: no error
    ],
)
def test_each_llp_error_bit_names_its_sensors(error, failing):
    assert sensor_faults(error) == failing


def test_the_bridge_says_which_of_its_sensors_fail(flights):
    f = flights()
    f.ready()
    s = f.ep.telemetry.sys_status(f.ep.state)
    for bit in (GYRO, ACCEL, MAG, BARO, RC, BATTERY, GEOFENCE, PREARM):
        assert bits(s, bit) == (True, True, True), hex(bit)
    llp = f.line.llp
    real = llp.flight_mode_bits
    llp.flight_mode_bits = lambda: real() | 0x10  # the compass fails
    f.run(1.5)  # LL_STATUS at 2 Hz
    s = f.ep.telemetry.sys_status(f.ep.state)
    assert bits(s, MAG) == (True, True, False)
    assert bits(s, GYRO) == (True, True, True)
    assert not bits(s, PREARM)[2]
    assert "compass failure" in (f.ep.state.vehicle_problem or "")
    llp.flight_mode_bits = real
    f.run(1.5)
    s = f.ep.telemetry.sys_status(f.ep.state)
    assert bits(s, MAG) == (True, True, True)
    f.backend.estimator._imu_time = f.backend.clock() - 1.0  # no IMU_CALCDATA for 1 s
    s = f.ep.telemetry.sys_status(f.backend.state())
    for bit in (GYRO, ACCEL, MAG, BARO):
        assert bits(s, bit) == (True, True, False), hex(bit)
