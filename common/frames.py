"""The one boundary between the model's frames and MAVLink's, and local <-> geodetic.

Inside (the paper's model, the simulator, the ground station's trajectories): world ENU
(x east, y north, z up, origin at the take-off point), body FLU (x forward, y left, z up),
yaw counter-clockwise from east. On the wire (MAVLink): local NED (x north, y east, z down),
body FRD, yaw clockwise from north. Every quantity crossing the boundary goes through one of
these functions; names carry the frame (`pos_enu`, `q_ned`). Round trips are tested.

Geodetic: positions near the origin map to latitude/longitude on a local tangent plane of
the WGS-84 ellipsoid (accurate to millimetres within a few kilometres of home).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeAlias

import numpy as np

__all__ = [
    "Vector",
    "body_to_local_ned",
    "enu_to_ned",
    "enu_to_ned_floats",
    "euler_enu_to_ned",
    "euler_ned_to_enu",
    "geodetic_to_local",
    "local_to_geodetic",
    "ned_to_enu",
    "ned_to_enu_floats",
    "quat_enu_flu_to_ned_frd",
    "quat_ned_frd_to_enu_flu",
    "rates_flu_to_frd",
    "rates_frd_to_flu",
    "yaw_enu_to_ned",
    "yaw_ned_to_enu",
    "yaw_rate_ned_to_enu",
]

Vector: TypeAlias = Sequence[float] | np.ndarray
"""A vector of three (a quaternion: four) numbers: a tuple, a list or a numpy array."""

_SQRT_HALF = math.sqrt(0.5)
# q_NE: rotation taking ENU coordinates to NED (a half turn about the (1, 1, 0)/sqrt2 axis)
_Q_NED_ENU = (0.0, _SQRT_HALF, _SQRT_HALF, 0.0)
_Q_ENU_NED = (0.0, -_SQRT_HALF, -_SQRT_HALF, -0.0)  # its conjugate
# q_FLU->FRD: a half turn about body x, and its conjugate
_Q_FLU_FRD = (0.0, 1.0, 0.0, 0.0)
_Q_FRD_FLU = (0.0, -1.0, -0.0, -0.0)

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


def enu_to_ned(v_enu: Vector) -> np.ndarray:
    """A world vector (position, velocity, acceleration) from ENU to NED."""
    return np.array([v_enu[1], v_enu[0], -v_enu[2]], dtype=float)


def enu_to_ned_floats(v_enu: Vector) -> tuple[float, float, float]:
    """`enu_to_ned` as three plain floats (the 50 Hz setpoint path: no array to build)."""
    return float(v_enu[1]), float(v_enu[0]), -float(v_enu[2])


def ned_to_enu(v_ned: Vector) -> np.ndarray:
    """A world vector from NED to ENU (the same swap, its own inverse)."""
    return np.array([v_ned[1], v_ned[0], -v_ned[2]], dtype=float)


ned_to_enu_floats = enu_to_ned_floats
"""`ned_to_enu` as three plain floats (the same swap, its own inverse)."""


def yaw_enu_to_ned(yaw_enu: float) -> float:
    """Heading from 'counter-clockwise from east' to 'clockwise from north', in [-pi, pi)."""
    return (math.pi / 2 - yaw_enu + math.pi) % (2 * math.pi) - math.pi


def yaw_ned_to_enu(yaw_ned: float) -> float:
    """Heading from 'clockwise from north' to 'counter-clockwise from east', in [-pi, pi)."""
    return (math.pi / 2 - yaw_ned + math.pi) % (2 * math.pi) - math.pi


def yaw_rate_ned_to_enu(rate_ned: float) -> float:
    """Yaw rate from clockwise (NED, about z down) to counter-clockwise (ENU, about z up)."""
    return -rate_ned


def body_to_local_ned(v_body: Vector, yaw_ned: float) -> list[float]:
    """A vector in the heading-aligned body frame (MAV_FRAME_BODY_NED: x forward, y right,
    z down, level) to local NED, for a vehicle heading `yaw_ned` (NaN components stay NaN)."""
    c, s = math.cos(yaw_ned), math.sin(yaw_ned)
    return [c * v_body[0] - s * v_body[1], s * v_body[0] + c * v_body[1], v_body[2]]


def rates_flu_to_frd(w_flu: Vector) -> np.ndarray:
    """Body rates (or any body vector) from FLU to FRD."""
    return np.array([w_flu[0], -w_flu[1], -w_flu[2]], dtype=float)


def rates_frd_to_flu(w_frd: Vector) -> np.ndarray:
    """Body rates (or any body vector) from FRD to FLU."""
    return np.array([w_frd[0], -w_frd[1], -w_frd[2]], dtype=float)


def _qmul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    # plain floats, every product kept (a zero's sign too): numpy's arithmetic on 4-vectors
    # gave the same numbers at five times the cost (50 Hz, several messages)
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def _canonical(q: tuple[float, float, float, float]) -> np.ndarray:
    """The unit quaternion of `q` with w >= 0 (a zero one as numpy divides it: NaN, or inf
    where the squares underflowed)."""
    norm = math.sqrt(sum(c * c for c in q))  # np.linalg.norm's sum, in the same order
    if norm == 0.0:
        with np.errstate(divide="ignore", invalid="ignore"):
            zero: np.ndarray = np.array(q) / norm
        return -zero if zero[0] < 0 else zero
    unit = [c / norm for c in q]
    return np.array([-c for c in unit] if unit[0] < 0 else unit)


def quat_enu_flu_to_ned_frd(q_enu_flu: Vector) -> np.ndarray:
    """Attitude (w, x, y, z) of body FLU in world ENU -> body FRD in world NED."""
    q = [float(c) for c in q_enu_flu]
    return _canonical(_qmul(_qmul(_Q_NED_ENU, q), _Q_FLU_FRD))


def quat_ned_frd_to_enu_flu(q_ned_frd: Vector) -> np.ndarray:
    """Attitude (w, x, y, z) of body FRD in world NED -> body FLU in world ENU."""
    q = [float(c) for c in q_ned_frd]
    return _canonical(_qmul(_qmul(_Q_ENU_NED, q), _Q_FRD_FLU))


def euler_enu_to_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles of FLU-in-ENU -> FRD-in-NED (roll same, pitch and yaw mirrored)."""
    return roll, -pitch, yaw_enu_to_ned(yaw)


def euler_ned_to_enu(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles of FRD-in-NED -> FLU-in-ENU."""
    return roll, -pitch, yaw_ned_to_enu(yaw)


def _radii(lat_rad: float) -> tuple[float, float]:
    """(meridian, prime vertical) radii of curvature [m] at a latitude."""
    s2 = math.sin(lat_rad) ** 2
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
    m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    return m, n


def local_to_geodetic(
    pos_enu: Vector, origin: tuple[float, float, float]
) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a local ENU position; `origin` likewise for (0,0,0)."""
    lat0, lon0, alt0 = origin
    m, n = _radii(math.radians(lat0))
    lat = lat0 + math.degrees(pos_enu[1] / m)
    lon = lon0 + math.degrees(pos_enu[0] / (n * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + pos_enu[2]


def geodetic_to_local(
    lat: float, lon: float, alt: float, origin: tuple[float, float, float]
) -> np.ndarray:
    """Local ENU position [m] of a geodetic point (the inverse of `local_to_geodetic`)."""
    lat0, lon0, alt0 = origin
    m, n = _radii(math.radians(lat0))
    east = math.radians(lon - lon0) * n * math.cos(math.radians(lat0))
    north = math.radians(lat - lat0) * m
    return np.array([east, north, alt - alt0])
