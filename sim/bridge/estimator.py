"""The bridge's state estimate from what the LLP reports over serial.

Attitude, body rates and the fused height and climb rate are the LLP's own (IMU_CALCDATA).
Horizontally the LLP reports only the receiver's 5 Hz fix (GPS_DATA), so the bridge runs the
same complementary filter as the simulated vehicle's estimator (`sim.estimator`): position
and velocity integrated from the accelerometers' specific force turned to the world frame,
pulled towards the latest fix with the estimator gains `xy_pos_gain` and `xy_vel_gain`.
The local origin is the first fix, unless one is given.
"""

from __future__ import annotations

import math

import numpy as np

from common.asctec import units
from common.asctec.packets import GpsData, ImuCalcData
from common.frames import geodetic_to_local
from sim.gains import EstimatorGains
from sim.mavlink.vehicle_backend import GpsReport
from sim.rotation import quat_from_euler, rot_from_quat

__all__ = ["BridgeEstimator"]

MAX_GAP = 0.2
"""Longest interval [s] the filter integrates over; after a longer silence it restarts from
the next fix."""


class BridgeEstimator:
    """World ENU, body FLU, SI; `take_imu` and `take_fix` with each new IMU_CALCDATA and
    GPS_DATA (the caller knows which are new)."""

    def __init__(
        self,
        axes: units.Axes,
        gains: EstimatorGains,
        origin: tuple[float, float, float] | None = None,
    ) -> None:
        self.axes = axes
        self.gains = gains
        self.origin = origin
        self.euler = (0.0, 0.0, 0.0)
        self.q = quat_from_euler(0.0, 0.0, 0.0)
        self.omega = np.zeros(3)
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.baro_height = 0.0
        self.gps = GpsReport(np.zeros(3), np.zeros(3), 0, 0, 99.0, 0)
        self.initialized = False
        self._imu_time: float | None = None
        self._height0: float | None = None

    @property
    def imu_time(self) -> float | None:
        """Arrival time of the last IMU_CALCDATA taken (None before the first)."""
        return self._imu_time

    def take_imu(self, t: float, p: ImuCalcData) -> float:
        """A new IMU_CALCDATA that arrived at `t`; returns the time since the one before
        (0 for the first)."""
        dt = t - self._imu_time if self._imu_time is not None else 0.0
        self._imu_time = t
        a = self.axes
        self.euler = units.attitude_from_llp(p.angle_nick, p.angle_roll, p.angle_yaw, a)
        self.q = quat_from_euler(*self.euler)
        self.omega = units.rates_from_llp(p.angvel_nick, p.angvel_roll, p.angvel_yaw, a)
        if self._height0 is None:
            self._height0 = p.height * 1e-3
        self.pos[2] = p.height * 1e-3 - self._height0
        self.vel[2] = p.dheight * 1e-3
        self.baro_height = p.height_reference * 1e-3 - self._height0
        if not self.initialized or not 0.0 < dt <= MAX_GAP:
            return dt
        f = units.specific_force_from_llp(p.acc_x_calib, p.acc_y_calib, p.acc_z_calib, a)
        acc = rot_from_quat(self.q) @ f
        g, fix = self.gains, self.gps
        for i in range(2):
            self.pos[i] += dt * (self.vel[i] + g.xy_pos_gain * (fix.pos_enu[i] - self.pos[i]))
            self.vel[i] += dt * (acc[i] + g.xy_vel_gain * (fix.vel_enu[i] - self.vel[i]))
        return dt

    def take_fix(self, p: GpsData) -> None:
        """A new GPS_DATA."""
        fix_3d = (p.status & 0x03) == 0x03
        lat, lon, alt = p.latitude * 1e-7, p.longitude * 1e-7, p.height * 1e-3
        if fix_3d and self.origin is None:
            self.origin = (lat, lon, alt)
        if self.origin is None:
            self.gps = GpsReport(np.zeros(3), np.zeros(3), 0, p.num_sv, 99.0, self.gps.samples + 1)
            return
        pos = geodetic_to_local(lat, lon, alt, self.origin)
        vel = np.array([p.speed_x * 1e-3, p.speed_y * 1e-3, self.vel[2]])
        hdop = max(0.5, p.horizontal_accuracy * 1e-3)
        self.gps = GpsReport(pos, vel, 3 if fix_3d else 0, p.num_sv, hdop, self.gps.samples + 1)
        if fix_3d and not self.initialized:
            self.pos[:2] = pos[:2]
            self.vel[:2] = vel[:2]
            self.initialized = True
        elif not fix_3d:
            self.initialized = False

    @property
    def heading_ok(self) -> bool:
        """The attitude has been heard at all."""
        return self._imu_time is not None and math.isfinite(self.euler[2])
