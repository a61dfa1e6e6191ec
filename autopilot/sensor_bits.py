"""SYS_STATUS's sensor bits (present, enabled, health) as PX4 sets them, with the geofence's as
ArduPilot reports it and MAVProxy reads it (docs/px4-compat.md, with the sources)."""

from __future__ import annotations

from autopilot.commander import Commander
from autopilot.failsafes import fence_configured, outside_fence
from autopilot.vehicle_backend import VehicleState
from common.mavlink.dialect import mavlink

__all__ = ["sensor_bits"]

M = mavlink
PX4_MAPPED = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_LOGGING
)
"""The bits PX4's SYS_STATUS stream fills from its health report (`SYS_STATUS.hpp`): a bit
that no check reports present and none fails reads present 0, enabled 0, health 1. The
others (rate, altitude and yaw control, terrain, flow, ...) PX4 leaves 0, and so does this
vehicle; the geofence and the pre-arm bit are this vehicle's own (docs/px4-compat.md)."""
ON_BOARD = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)
"""Present on both vehicles: the IMU, magnetometer and barometer (`sim.sensors`; on the real
one the LLP's), the position estimate, the motors (PX4 only with ESC telemetry; without it
MAVProxy would show a safety switch on, which this vehicle does not have)."""
GPS = M.MAV_SYS_STATUS_SENSOR_GPS
ATTITUDE = M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
"""PX4's `attitude_estimate`: never present; unhealthy while there is no attitude estimate."""
GEOFENCE = M.MAV_SYS_STATUS_GEOFENCE
PREARM = M.MAV_SYS_STATUS_PREARM_CHECK


def sensor_bits(st: VehicleState, commander: Commander) -> tuple[int, int, int]:
    """SYS_STATUS's present, enabled and health bits: PX4's rules for its sensors and
    subsystems (enabled = present or failing), the geofence's as ArduPilot reports it
    (present and enabled while a limit is set, unhealthy only while outside it), and
    the pre-arm bit present, enabled and healthy when arming would pass its checks and
    the vehicle is inside the fence (docs/px4-compat.md)."""
    p = commander.params
    present, failing = ON_BOARD, st.sensor_faults & ON_BOARD
    if st.estimator_ok and st.position_ok:  # PX4: present while the EKF fuses GPS
        present |= GPS
    if st.gps.fix_type < 3:
        failing |= GPS
    if not st.position_ok:
        failing |= M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    if not st.estimator_ok:
        failing |= ATTITUDE
    if st.battery.voltage > 0:  # the bridge: none until LL_STATUS says
        present |= M.MAV_SYS_STATUS_SENSOR_BATTERY
    if not (st.battery.voltage > 0 and st.battery.remaining >= p.battery_warn):
        failing |= M.MAV_SYS_STATUS_SENSOR_BATTERY
    if st.rc_ok is not None:  # the bridge: its safety pilot's R/C, needed to fly
        present |= M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        if not st.rc_ok:
            failing |= M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    health = PX4_MAPPED & ~failing
    enabled = present | (PX4_MAPPED & ~health)
    if fence_configured(p):
        present |= GEOFENCE
        enabled |= GEOFENCE
    breached = outside_fence(st.pos_enu - commander.home_enu, p)
    if not breached:
        health |= GEOFENCE
    present |= PREARM
    enabled |= PREARM
    if not breached and commander.preflight_problem(st) is None:
        health |= PREARM
    return present, enabled, health
