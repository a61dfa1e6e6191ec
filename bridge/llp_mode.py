"""What LL_STATUS.flightMode says, and whether the bridge may command the LLP in it.

The bridge flies the LLP in acc mode (sticks: tilt, yaw rate, thrust) with the serial
interface enabled by the R/C's switch. In height or GPS mode the same sticks mean a climb
rate and speeds (a hover thrust would be a descent at about 0.75 m/s); with the switch off
the LLP ignores the commands while the bridge's integrators would wind up; in emergency (R/C
link lost) or with a calibration error the vehicle must not be armed. docs/asctec-protocol.md
§1.6 has the bits (documented for the SPI copy; the props-off check confirms them on the
vehicle).
"""

from __future__ import annotations

from common.mavlink.dialect import mavlink

M = mavlink

__all__ = ["IMU_SENSORS", "MODE_MASK", "describe", "mode_problem", "sensor_faults"]

ACC, HEIGHT, POS = 0x01, 0x02, 0x04
MODE_MASK = 0x0F
SERIAL_ENABLED, SERIAL_ACTIVE, EMERGENCY = 0x20, 0x40, 0x80
ERRORS = {
    0x10: "compass failure",
    0x100: "calibration error",
    0x200: "gyro calibration error",
    0x400: "acc calibration error",
    0x800: "ADC start-up error",
    0x1000: "flying blocked",
    0x2000: "motor start blocked",
    0x4000: "magnetic field strength error",
    0x8000: "magnetic inclination error",
}
IMU_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
)
"""The SYS_STATUS sensors whose data comes in IMU_CALCDATA (rates, accelerations, the
magnetometer, the pressure height)."""
SENSOR_ERRORS = {
    0x10: M.MAV_SYS_STATUS_SENSOR_3D_MAG,
    0x100: M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    0x200: M.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    0x400: M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    0x800: M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    0x4000: M.MAV_SYS_STATUS_SENSOR_3D_MAG,
    0x8000: M.MAV_SYS_STATUS_SENSOR_3D_MAG,
}
"""The SYS_STATUS sensors each error bit says is failing: the compass's three on the
magnetometer, the calibration errors on the IMU (the general one on both its gyros and
accelerometers), the ADC start-up error on what the ADC reads (the analog gyros,
accelerometers and pressure sensor)."""
MODES = {ACC: "acc", ACC | HEIGHT: "height", ACC | HEIGHT | POS: "GPS"}


def _mode(bits: int) -> str:
    return MODES.get(bits & MODE_MASK, f"mode {bits & MODE_MASK:#x}")


def describe(bits: int) -> str:
    """flightMode in words, e.g. "acc, serial enabled, active"."""
    bits &= 0xFFFF  # an int16 on the wire
    words = [_mode(bits)]
    words.append("serial enabled" if bits & SERIAL_ENABLED else "serial switch off")
    if bits & SERIAL_ACTIVE:
        words.append("active")
    if bits & EMERGENCY:
        words.append("EMERGENCY (R/C link lost)")
    words += [text for bit, text in ERRORS.items() if bits & bit]
    return ", ".join(words)


def mode_problem(bits: int) -> str | None:
    """Why the bridge may not command the LLP in this flightMode (None: it may)."""
    bits &= 0xFFFF
    if bits & EMERGENCY:
        return "LLP in emergency: R/C link lost"
    errors = [text for bit, text in ERRORS.items() if bits & bit]
    if errors:
        return f"LLP reports {', '.join(errors)}"
    if not bits & SERIAL_ENABLED:
        return "R/C serial switch off"
    if bits & MODE_MASK != ACC:
        return f"LLP in {_mode(bits)} mode: the bridge commands acc mode"
    return None


def sensor_faults(bits: int) -> int:
    """The SYS_STATUS sensor bits flightMode's error bits say are failing."""
    out = 0
    for bit, sensors in SENSOR_ERRORS.items():
        if bits & bit:
            out |= sensors
    return out
