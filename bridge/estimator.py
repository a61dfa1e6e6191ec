"""The bridge's state estimate from what the LLP reports over serial.

Attitude, body rates and the fused height and climb rate are the LLP's own (IMU_CALCDATA).
Horizontally the LLP reports only the receiver's 5 Hz fix (GPS_DATA), so the bridge runs the
same complementary filter as the simulated vehicle's estimator (`sim.estimator`): position
and velocity integrated from the accelerometers' specific force turned to the world frame,
pulled towards the latest fix with the estimator gains `xy_pos_gain` and `xy_vel_gain`.
The local origin is the first fix, unless one is given.

A fix is gated: one further than max(`GATE_POS`, `GATE_HDOP` x HDOP) from the estimate, or
with a speed more than `GATE_VEL` plus `GATE_VEL_FRACTION` of its own off, is rejected, until
fixes have disagreed for `REGATE` seconds (then the estimate restarts from the fix: a
receiver that really moved). Only a fresh fix (`FIX_FRESH`) pulls the filter: while fixes are
rejected it runs on the accelerometers, not towards a fix left behind. The position is
trusted (`position_ok`) while a 3D fix was accepted within `POSITION_TIMEOUT`: one rejected
fix (multipath) is not a lost position.

Heights are the LLP's own (zero where it was powered, on the ground): a bridge restarted in
flight keeps the vehicle's height above the ground. A jump of the reported height that its
climb rate does not explain (a firmware that zeroes the height when the motors start, as
SDK 3's does) is absorbed, so the height stays continuous.
"""

from __future__ import annotations

import math

import numpy as np

from asctec import units
from asctec.packets import GpsData, ImuCalcData
from autopilot.vehicle_backend import GpsReport
from common.frames import geodetic_to_local
from sim.gains import EstimatorGains
from sim.rotation import quat_from_euler, rot_from_quat

__all__ = ["BridgeEstimator"]

MAX_GAP = 0.2
"""Longest interval [s] the filter integrates over; after a longer silence it restarts from
the next fix."""
GATE_POS = 3.0
"""Smallest position innovation [m] that rejects a fix."""
GATE_HDOP = 5.0
"""Position innovations beyond this many HDOP reject a fix."""
GATE_VEL = 2.0
"""Speed innovation [m/s] that rejects a fix at rest."""
GATE_VEL_FRACTION = 0.5
"""The speed gate grows by this fraction of the fix's speed (the estimate lags in a dash)."""
FIX_FRESH = 0.4
"""Seconds a fix pulls the filter (two receiver periods)."""
REGATE = 3.0
"""Seconds of rejected fixes after which the estimate restarts from the fix."""
POSITION_TIMEOUT = 1.0
"""Seconds without an accepted fix after which the position is not trusted."""
HEIGHT_JUMP = 0.3
"""A change of the reported height [m] beyond what its climb rate explains in one sample:
a re-zero, absorbed."""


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
        self.specific_force = np.array([0.0, 0.0, units.G])  # body FLU [m/s^2]
        self.gps = GpsReport(np.zeros(3), np.zeros(3), 0, 0, 99.0, 0)
        self.initialized = False
        self.rejected = 0  # fixes rejected by the gate
        self.resets = 0  # restarts after `REGATE` of rejections
        self._imu_time: float | None = None
        self._height_raw: float | None = None  # the last reported height [m]
        self._height_shift = 0.0  # re-zeros absorbed [m]
        self._accepted = -math.inf  # arrival of the last accepted 3D fix
        self._rejecting_since: float | None = None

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
        height, climb = p.height * 1e-3, p.dheight * 1e-3
        if self._height_raw is not None and 0.0 < dt <= MAX_GAP:
            jump = height - self._height_raw - climb * dt
            if abs(jump) > HEIGHT_JUMP:
                self._height_shift += jump
        self._height_raw = height
        self.pos[2] = height - self._height_shift
        self.vel[2] = climb
        self.baro_height = p.height_reference * 1e-3 - self._height_shift
        f = units.specific_force_from_llp(p.acc_x_calib, p.acc_y_calib, p.acc_z_calib, a)
        self.specific_force = f
        if not self.initialized or not 0.0 < dt <= MAX_GAP:
            return dt
        acc = rot_from_quat(self.q) @ f
        g, fix = self.gains, self.gps
        pull = 1.0 if t - self._accepted <= FIX_FRESH else 0.0
        # the pull's exact step, not gain x dt: after a gap (up to MAX_GAP) with a high gain,
        # a first-order step would carry the estimate past the fix
        kp = pull * -math.expm1(-g.xy_pos_gain * dt)
        kv = pull * -math.expm1(-g.xy_vel_gain * dt)
        for i in range(2):
            self.pos[i] += dt * self.vel[i] + kp * (fix.pos_enu[i] - self.pos[i])
            self.vel[i] += dt * acc[i] + kv * (fix.vel_enu[i] - self.vel[i])
        return dt

    def take_fix(self, p: GpsData, t: float) -> None:
        """A new GPS_DATA that arrived at `t`."""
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
        if fix_3d and self.initialized and not self._plausible(pos, vel, hdop, t):
            return
        self.gps = GpsReport(pos, vel, 3 if fix_3d else 0, p.num_sv, hdop, self.gps.samples + 1)
        if fix_3d and not self.initialized:
            self.pos[:2] = pos[:2]
            self.vel[:2] = vel[:2]
            self.initialized = True
        elif not fix_3d:
            self.initialized = False
        if fix_3d:
            self._accepted = t

    def _plausible(self, pos: np.ndarray, vel: np.ndarray, hdop: float, t: float) -> bool:
        """The gate: False rejects the fix; after `REGATE` s of rejections the estimate
        restarts from it."""
        off = math.hypot(pos[0] - self.pos[0], pos[1] - self.pos[1])
        fast = math.hypot(vel[0] - self.vel[0], vel[1] - self.vel[1])
        speed_gate = GATE_VEL + GATE_VEL_FRACTION * math.hypot(vel[0], vel[1])
        if off <= max(GATE_POS, GATE_HDOP * hdop) and fast <= speed_gate:
            self._rejecting_since = None
            return True
        if self._rejecting_since is None:
            self._rejecting_since = t
        if t - self._rejecting_since < REGATE:
            self.rejected += 1
            return False
        self._rejecting_since = None
        self.resets += 1
        self.initialized = False  # restart from this fix
        return True

    def position_ok(self, now: float) -> bool:
        """The horizontal estimate is trusted: a 3D fix accepted within `POSITION_TIMEOUT`."""
        return self.initialized and now - self._accepted <= POSITION_TIMEOUT

    @property
    def heading_ok(self) -> bool:
        """The attitude has been heard at all."""
        return self._imu_time is not None and math.isfinite(self.euler[2])
