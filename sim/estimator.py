"""The onboard state estimator: complementary filters that fuse the sensors at 1 kHz.

- Attitude: Mahony's explicit complementary filter. Gyro rates are integrated; the gravity
  direction from the accelerometers corrects roll and pitch, the magnetometer corrects the
  heading only; the gyro bias is learnt from the same corrections.
- Height: a third-order complementary filter of the barometer and the vertical specific force
  (height, vertical speed, accelerometer bias), three poles at -`alt_crossover`.
- Horizontal: position and velocity from the accelerometers, pulled towards the latest GPS fix.
  The fix is late by the receiver's latency and the filter does not undo it: this is where the
  attitude-to-speed delay L of eq. 13 comes from (model notes), see docs/calibration.md.

The controllers see only this estimate, never the true state. Called by `sim.step`.
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import Record, kernel
from sim.rotation import euler_from_quat, quat_from_euler, quat_normalize, rot_rows

EST_DTYPE = np.dtype(
    [
        ("q", "f8", (4,)),  # attitude estimate q_WB
        ("euler", "f8", (3,)),  # roll, pitch, yaw [rad]
        ("omega", "f8", (3,)),  # bias-corrected body rates [rad/s]
        ("gyro_bias", "f8", (3,)),
        ("pos", "f8", (3,)),  # world ENU [m]
        ("vel", "f8", (3,)),  # world ENU [m/s]
        ("acc_bias_z", "f8"),
        ("baro_height", "f8"),  # latest barometer sample, held
        ("gps_pos", "f8", (3,)),  # latest GPS fix, held
        ("gps_vel", "f8", (3,)),
        ("initialized", "f8"),
    ],
    align=True,
)


@kernel
def estimator_init(e: Record, s: Record, field: tuple[float, float, float]) -> None:
    """Start from the first readings: tilt from gravity, heading from the field (`field`, the
    world's, `sim.sensors.mag.field_W`), fixes as is."""
    ax, ay, az = s.accel[0], s.accel[1], s.accel[2]
    roll = math.atan2(ay, az)
    pitch = math.atan2(-ax, math.sqrt(ay * ay + az * az))
    q0 = quat_from_euler(roll, pitch, 0.0)
    R = rot_rows(q0)
    mx = R[0][0] * s.mag[0] + R[0][1] * s.mag[1] + R[0][2] * s.mag[2]
    my = R[1][0] * s.mag[0] + R[1][1] * s.mag[1] + R[1][2] * s.mag[2]
    rx, ry = field[0], field[1]
    yaw = math.atan2(ry, rx) - math.atan2(my, mx)
    e.q[:] = quat_from_euler(roll, pitch, yaw)
    e.gyro_bias[:] = 0.0
    e.omega[:] = s.gyro
    e.baro_height = s.baro_height
    for i in range(3):
        e.gps_pos[i] = s.gps_pos[i]
        e.gps_vel[i] = s.gps_vel[i]
        e.pos[i] = s.gps_pos[i]
        e.vel[i] = 0.0
    e.pos[2] = s.baro_height
    e.acc_bias_z = 0.0
    r, p, y = euler_from_quat(e.q)
    e.euler[0], e.euler[1], e.euler[2] = r, p, y
    e.initialized = 1.0


@kernel
def _attitude_update(
    e: Record, s: Record, eg: Record, env: Record, field: tuple[float, float, float], dt: float
) -> None:
    R = rot_rows(e.q)  # tuples: no array made
    ex = ey = ez = 0.0  # direction errors, body frame, each weighted by its gain
    bx = by = bz = 0.0  # the same, unweighted, for the bias integral
    ax, ay, az = s.accel[0], s.accel[1], s.accel[2]
    an = math.sqrt(ax * ax + ay * ay + az * az)
    if 0.5 * env.gravity < an < 1.5 * env.gravity:
        # measured "up" in the body against the estimate's R^T e_z
        ux, uy, uz = ax / an, ay / an, az / an
        vx, vy, vz = R[2][0], R[2][1], R[2][2]
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        ex, ey, ez = eg.att_acc_gain * cx, eg.att_acc_gain * cy, eg.att_acc_gain * cz
        bx, by, bz = cx, cy, cz
    mwx = R[0][0] * s.mag[0] + R[0][1] * s.mag[1] + R[0][2] * s.mag[2]
    mwy = R[1][0] * s.mag[0] + R[1][1] * s.mag[1] + R[1][2] * s.mag[2]
    rx, ry = field[0], field[1]
    nm = math.sqrt(mwx * mwx + mwy * mwy)
    nr = math.sqrt(rx * rx + ry * ry)
    if nm > 1e-6 and nr > 1e-6:
        # heading error about world z, taken into the body frame
        hz = (mwx * ry - mwy * rx) / (nm * nr)
        ex += eg.att_mag_gain * R[2][0] * hz
        ey += eg.att_mag_gain * R[2][1] * hz
        ez += eg.att_mag_gain * R[2][2] * hz
        bx += R[2][0] * hz
        by += R[2][1] * hz
        bz += R[2][2] * hz
    e.gyro_bias[0] -= eg.gyro_bias_gain * bx * dt
    e.gyro_bias[1] -= eg.gyro_bias_gain * by * dt
    e.gyro_bias[2] -= eg.gyro_bias_gain * bz * dt
    for i in range(3):
        e.omega[i] = s.gyro[i] - e.gyro_bias[i]
    wx, wy, wz = e.omega[0] + ex, e.omega[1] + ey, e.omega[2] + ez
    qw, qx, qy, qz = e.q[0], e.q[1], e.q[2], e.q[3]
    h = 0.5 * dt
    e.q[0] = qw + h * (-qx * wx - qy * wy - qz * wz)
    e.q[1] = qx + h * (qw * wx + qy * wz - qz * wy)
    e.q[2] = qy + h * (qw * wy - qx * wz + qz * wx)
    e.q[3] = qz + h * (qw * wz + qx * wy - qy * wx)
    quat_normalize(e.q)
    r, p, y = euler_from_quat(e.q)
    e.euler[0], e.euler[1], e.euler[2] = r, p, y


@kernel
def estimator_update(
    e: Record, s: Record, eg: Record, env: Record, field: tuple[float, float, float], dt: float
) -> None:
    """One estimator step on the current sensor record; `field` is the world's magnetic field
    (`sim.sensors.mag.field_W`, four trigonometric functions: taken once per call of the
    1 kHz loop)."""
    if e.initialized == 0.0:
        estimator_init(e, s, field)
        return
    _attitude_update(e, s, eg, env, field, dt)
    R = rot_rows(e.q)
    ax, ay, az = s.accel[0], s.accel[1], s.accel[2]
    acc_W = (
        R[0][0] * ax + R[0][1] * ay + R[0][2] * az,
        R[1][0] * ax + R[1][1] * ay + R[1][2] * az,
        R[2][0] * ax + R[2][1] * ay + R[2][2] * az - env.gravity,
    )
    # height: barometer (held between samples) against vertical acceleration
    e.baro_height = s.baro_height
    wc = eg.alt_crossover
    err = e.baro_height - e.pos[2]
    e.pos[2] += dt * (e.vel[2] + 3.0 * wc * err)
    e.vel[2] += dt * (acc_W[2] - e.acc_bias_z + 3.0 * wc * wc * err)
    e.acc_bias_z -= dt * wc * wc * wc * err
    # horizontal: accelerometers pulled towards the latest (late) GPS fix
    for i in range(3):
        e.gps_pos[i] = s.gps_pos[i]
        e.gps_vel[i] = s.gps_vel[i]
    for i in range(2):
        e.pos[i] += dt * (e.vel[i] + eg.xy_pos_gain * (e.gps_pos[i] - e.pos[i]))
        e.vel[i] += dt * (acc_W[i] + eg.xy_vel_gain * (e.gps_vel[i] - e.vel[i]))
