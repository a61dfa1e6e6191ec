"""What the onboard controllers are asked to do: the setpoint record and its constructors.

A setpoint follows PX4's convention that NaN means "not set": a position setpoint may carry
a velocity and an acceleration feed-forward, a velocity setpoint has NaN positions, and so on,
per axis, as the ignore bits of SET_POSITION_TARGET_LOCAL_NED say. World ENU, body FLU, SI.
Filled by the MAVLink endpoint's offboard and auto modes and by tests; read by
`sim.control.cascade`.
"""

from __future__ import annotations

import math

import numpy as np

from common.frames import Vector
from sim.jit import Record

KIND_NONE, KIND_LOCAL, KIND_ATTITUDE, KIND_RATES = 0.0, 1.0, 2.0, 3.0
"""Setpoint kinds: none (hold still), local position/velocity/acceleration, attitude + thrust,
body rates + thrust."""

SETPOINT_DTYPE = np.dtype(
    [
        ("kind", "f8"),
        ("pos", "f8", (3,)),  # [m]
        ("vel", "f8", (3,)),  # [m/s]
        ("acc", "f8", (3,)),  # [m/s^2]
        ("yaw", "f8"),  # [rad], ENU: 0 = facing east, counter-clockwise positive
        ("yaw_rate", "f8"),  # [rad/s]
        ("q", "f8", (4,)),  # attitude q_WB (w, x, y, z)
        ("rates", "f8", (3,)),  # body rates [rad/s]
        ("thrust", "f8"),  # collective thrust, 0..1 of the maximum
    ],
    align=True,
)

_NAN3 = (np.nan, np.nan, np.nan)


def _vec(v: Vector | None) -> tuple[float, float, float]:
    if v is None:
        return _NAN3
    if len(v) != 3:
        raise ValueError(f"expected 3 components, got {len(v)}")
    return float(v[0]), float(v[1]), float(v[2])


_UNSET_REST = (math.nan,) * (sum(SETPOINT_DTYPE[n].itemsize for n in ("q", "rates", "thrust")) // 8)
"""The float64s after yaw_rate (q, rates, thrust), unset."""

_EMPTY = np.zeros(1, SETPOINT_DTYPE)
for _name in SETPOINT_DTYPE.names or ():
    _EMPTY[0][_name] = np.nan
_EMPTY[0]["kind"] = KIND_NONE


def copy_setpoint(sp: np.ndarray) -> np.ndarray:
    """A copy of a one-element setpoint array, made from its bytes: numpy copies a
    structured array six times as slowly, and setpoints come at 50 Hz."""
    return np.frombuffer(bytearray(sp.tobytes()), SETPOINT_DTYPE)


def empty_setpoint() -> np.ndarray:
    """A one-element setpoint array with every field unset."""
    return copy_setpoint(_EMPTY)


def local_setpoint(
    pos: Vector | None = None,
    vel: Vector | None = None,
    acc: Vector | None = None,
    yaw: float | None = None,
    yaw_rate: float | None = None,
) -> np.ndarray:
    """Position, velocity and/or acceleration setpoint (components may be NaN)."""
    # the record's fields are 20 float64 in a row: one flat array, seen as the record, costs
    # a third of setting its fields one by one (setpoints come at 50 Hz)
    flat = [
        KIND_LOCAL,
        *_vec(pos),
        *_vec(vel),
        *_vec(acc),
        math.nan if yaw is None else float(yaw),
        math.nan if yaw_rate is None else float(yaw_rate),
        *_UNSET_REST,
    ]
    return np.array(flat).view(SETPOINT_DTYPE)


def attitude_setpoint(q_WB: Vector, thrust: float) -> np.ndarray:
    """Attitude (quaternion) and collective thrust (0..1) setpoint."""
    sp = empty_setpoint()
    sp[0]["kind"] = KIND_ATTITUDE
    sp[0]["q"] = tuple(float(v) for v in q_WB)
    sp[0]["thrust"] = float(thrust)
    return sp


def rates_setpoint(rates_B: Vector, thrust: float) -> np.ndarray:
    """Body rates and collective thrust (0..1) setpoint."""
    sp = empty_setpoint()
    sp[0]["kind"] = KIND_RATES
    sp[0]["rates"] = _vec(rates_B)
    sp[0]["thrust"] = float(thrust)
    return sp


def as_setpoint(sp: np.ndarray) -> Record:
    """The record of a one-element setpoint array; TypeError if `sp` is not one."""
    if not isinstance(sp, np.ndarray) or sp.dtype != SETPOINT_DTYPE:
        raise TypeError("expected a sim.setpoint record")
    return sp.reshape(-1)[0]


def setpoint_bytes(sp: np.ndarray) -> bytes:
    """The bytes of a one-element setpoint array (TypeError if `sp` is not one), to copy
    into another through a byte view of it made once (`a.data.cast("B")`): the same
    bits at a sixth of the cost of assigning the record (setpoints come at 50 Hz)."""
    if not isinstance(sp, np.ndarray) or sp.dtype != SETPOINT_DTYPE or sp.size != 1:
        raise TypeError("expected a one-element sim.setpoint record array")
    return sp.tobytes()
