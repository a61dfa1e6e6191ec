"""LLP counts and axes against the model's SI units, world ENU and body FLU.

Scales (docs/asctec-protocol.md §1.6-1.8): angles 1/1000 deg, rates 1/64.8 deg/s,
accelerations 1/10000 g, heights mm; sticks: ±2047 = ±51.2° tilt (K_stick 25 mdeg per
count), yaw ±2047 = ±245.6 deg/s (K_stick_yaw 120 mdeg/s per count), thrust 0..4095.

Axes depend on the LLP firmware (§1.6, §7.5), so both are here and the emulator and the
bridge take the same choice:
- "ned" (2012 firmware on): roll right wing down, nick (pitch) nose up, yaw a heading
  clockwise from north 0..360°, body axes forward-right-down;
- "ccny" (older firmware, as the CCNY driver reads it): roll, yaw, their rates and the
  accelerations are ENU/FLU negated, pitch as is.
The sticks follow the angles: a pitch stick count asks for the nick angle of the same sign.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

__all__ = [
    "ANGLE",
    "RATE",
    "STICK_MAX",
    "THRUST_MAX",
    "Axes",
    "G",
    "attitude_from_llp",
    "attitude_to_llp",
    "climb_from_stick",
    "rates_from_llp",
    "rates_to_llp",
    "specific_force_from_llp",
    "specific_force_to_llp",
    "sticks_from_tilt",
    "tilt_from_sticks",
    "yaw_rate_from_stick",
    "yaw_rate_to_stick",
]

Axes = Literal["ned", "ccny"]
AXES: tuple[str, ...] = ("ned", "ccny")
ANGLE = 1000.0  # counts per degree
RATE = 64.8  # counts per deg/s
G = 9.81  # the LLP's g [m/s^2] (acc_*_calib: 10000 = 1 g)
ACC = 10000.0 / G  # counts per m/s^2
STICK_MAX = 2047
THRUST_MAX = 4095
K_STICK = 25.0  # mdeg of tilt per pitch/roll count
K_STICK_YAW = 120.0  # mdeg/s of yaw rate per yaw count
GPS_SPEED_FULL = 3.0  # [m/s] of a full pitch/roll stick in GPS mode
CLIMB_FULL = 2.0  # [m/s] of a full thrust stick from its centre (GPS mode)


def _check(axes: str) -> None:
    if axes not in AXES:
        raise ValueError(f"axes must be one of {', '.join(AXES)}, not {axes!r}")


def _wrap360(deg: float) -> float:
    return deg % 360.0


def attitude_to_llp(roll: float, pitch: float, yaw: float, axes: Axes) -> tuple[int, int, int]:
    """(angle_nick, angle_roll, angle_yaw) counts of an ENU/FLU attitude [rad]."""
    _check(axes)
    r, p, y = math.degrees(roll), math.degrees(pitch), math.degrees(yaw)
    if axes == "ned":
        nick, rl, yw = -p, r, _wrap360(90.0 - y)
    else:
        nick, rl, yw = p, -r, _wrap360(-y)
    return round(nick * ANGLE), round(rl * ANGLE), round(yw * ANGLE) % 360000


def attitude_from_llp(nick: int, roll: int, yaw: int, axes: Axes) -> tuple[float, float, float]:
    """ENU/FLU (roll, pitch, yaw) [rad, yaw in ±pi] of LLP angle counts."""
    _check(axes)
    n, r, y = nick / ANGLE, roll / ANGLE, yaw / ANGLE
    out = (r, -n, 90.0 - y) if axes == "ned" else (-r, n, -y)
    yaw_deg = (out[2] + 180.0) % 360.0 - 180.0
    return math.radians(out[0]), math.radians(out[1]), math.radians(yaw_deg)


def _flip(axes: Axes) -> np.ndarray:
    """Signs taking body FLU (x, y, z) to the LLP's body axes."""
    return np.array([1.0, -1.0, -1.0]) if axes == "ned" else np.array([-1.0, 1.0, -1.0])


def rates_to_llp(omega_flu: np.ndarray, axes: Axes) -> tuple[int, int, int]:
    """(angvel_nick, angvel_roll, angvel_yaw) counts of body rates [rad/s, FLU]."""
    _check(axes)
    w = np.degrees(np.asarray(omega_flu, dtype=float)) * _flip(axes) * RATE
    return round(w[1]), round(w[0]), round(w[2])


def rates_from_llp(nick: int, roll: int, yaw: int, axes: Axes) -> np.ndarray:
    """Body rates [rad/s, FLU] of LLP rate counts."""
    _check(axes)
    rates: np.ndarray = np.radians(np.array([roll, nick, yaw], dtype=float) / RATE) * _flip(axes)
    return rates


def _acc_flip(axes: Axes) -> np.ndarray:
    return np.array([1.0, -1.0, -1.0]) if axes == "ned" else -np.ones(3)


def specific_force_to_llp(f_flu: np.ndarray, axes: Axes) -> tuple[int, int, int]:
    """acc_x/y/z_calib counts of the accelerometers' specific force [m/s^2, FLU]."""
    _check(axes)
    a = np.asarray(f_flu, dtype=float) * _acc_flip(axes) * ACC
    x, y, z = (int(max(-32768, min(32767, round(v)))) for v in a)
    return x, y, z


def specific_force_from_llp(ax: int, ay: int, az: int, axes: Axes) -> np.ndarray:
    """Specific force [m/s^2, FLU] of acc_*_calib counts."""
    _check(axes)
    force: np.ndarray = np.array([ax, ay, az], dtype=float) / ACC * _acc_flip(axes)
    return force


def _stick(v: float, limit: int = STICK_MAX) -> int:
    return int(max(-limit, min(limit, round(v))))


def sticks_from_tilt(roll: float, pitch: float, axes: Axes) -> tuple[int, int]:
    """(pitch, roll) stick counts asking for an ENU/FLU roll and pitch [rad]."""
    nick, rl, _ = attitude_to_llp(roll, pitch, 0.0, axes)
    return _stick(nick / K_STICK), _stick(rl / K_STICK)


def tilt_from_sticks(pitch_stick: int, roll_stick: int, axes: Axes) -> tuple[float, float]:
    """The ENU/FLU (roll, pitch) [rad] that stick counts ask for."""
    r, p, _ = attitude_from_llp(round(pitch_stick * K_STICK), round(roll_stick * K_STICK), 0, axes)
    return r, p


def yaw_rate_to_stick(rate_enu: float, axes: Axes, limit: int = STICK_MAX) -> int:
    """Yaw stick counts for a yaw rate [rad/s, ENU: counter-clockwise positive], clamped to
    ±limit (the bridge keeps it below the motor-toggle gesture)."""
    _check(axes)
    return _stick(-math.degrees(rate_enu) * 1000.0 / K_STICK_YAW, limit)


def yaw_rate_from_stick(stick: int, axes: Axes) -> float:
    """The yaw rate [rad/s, ENU] a yaw stick count asks for."""
    _check(axes)
    return -math.radians(stick * K_STICK_YAW / 1000.0)


def climb_from_stick(thrust_stick: int) -> float:
    """Climb rate [m/s] of a thrust stick in GPS or height mode (centre 2047: hold)."""
    return (thrust_stick - 2047) / 2048.0 * CLIMB_FULL
