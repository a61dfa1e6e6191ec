"""Offboard setpoints from MAVLink: SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT
and SET_ATTITUDE_TARGET turned into `sim.setpoint` records in the model's frames, or refused.

Pure functions: a message and what they need of the vehicle in, a setpoint (world ENU,
body FLU, NaN for what the type_mask leaves unset) or the reason for refusing it out. The
endpoint hands an accepted setpoint to the commander (it is proof of life in every mode, as
on PX4) and counts and reports a refusal. The checks are PX4's (unsupported frames, FORCE,
every field ignored) plus bounds on absurd values (docs/px4-compat.md).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.limits import FARTHEST, FASTEST
from autopilot.vehicle_backend import VehicleState
from common.frames import (
    Vector,
    body_to_local_ned,
    geodetic_to_local,
    ned_to_enu,
    ned_to_enu_floats,
    quat_ned_frd_to_enu_flu,
    rates_frd_to_flu,
    yaw_enu_to_ned,
    yaw_ned_to_enu,
    yaw_rate_ned_to_enu,
)
from common.mavlink.dialect import (
    IGNORE_FORCE,
    IGNORE_YAW,
    IGNORE_YAW_RATE,
    VECTOR_BITS,
    AttitudeMask,
    Message,
    mavlink,
)
from sim.setpoint import attitude_setpoint, local_setpoint, rates_setpoint

__all__ = ["MAX_POSITION", "decode_setpoint"]

M = mavlink
MAX_POSITION = FARTHEST
"""[m] A setpoint farther from the origin is absurd for this vehicle."""
MAX_SPEED = FASTEST  # [m/s]
MAX_ACCEL = 50.0  # [m/s^2]
MAX_YAW = 4 * math.pi  # [rad]
MAX_YAW_RATE = 20.0  # [rad/s]
MAX_BODY_RATE = 20.0  # [rad/s]
LOCAL_FRAMES = (
    M.MAV_FRAME_LOCAL_NED,
    M.MAV_FRAME_LOCAL_OFFSET_NED,
    M.MAV_FRAME_BODY_NED,
    M.MAV_FRAME_BODY_OFFSET_NED,
)
BODY_FRAMES = (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED)
GLOBAL_FRAMES = (
    M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
)
_GROUPS = tuple(zip(VECTOR_BITS, (MAX_POSITION, MAX_SPEED, MAX_ACCEL), strict=True))

Vectors = tuple[list[float], list[float], list[float]]


def decode_setpoint(
    msg: Message, st: VehicleState, origin: tuple[float, float, float], home_alt_amsl: float
) -> np.ndarray | str:
    """The setpoint an offboard message asks for, or why it is refused. `st` is the
    vehicle now (for body and offset frames), `origin` the geodetic point of the local
    origin and `home_alt_amsl` home's altitude (for relative global altitudes)."""
    kind = msg.get_type()
    if kind == "SET_POSITION_TARGET_LOCAL_NED":
        return decode_local_target(msg, st)
    if kind == "SET_POSITION_TARGET_GLOBAL_INT":
        return decode_global_target(msg, origin, home_alt_amsl)
    return decode_attitude_target(msg)


def decode_local_target(msg: Message, st: VehicleState) -> np.ndarray | str:
    """SET_POSITION_TARGET_LOCAL_NED as a world-ENU setpoint, or why it is refused."""
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        return f"coordinate frame {frame} unsupported"
    vectors = masked_vectors(msg, (msg.x, msg.y, msg.z))
    if isinstance(vectors, str):
        return vectors
    pos, vel, acc = vectors
    if frame in BODY_FRAMES:
        yaw_ned = yaw_enu_to_ned(st.euler_enu[2])
        pos, vel, acc = (body_to_local_ned(v, yaw_ned) for v in (pos, vel, acc))
    pos_enu: Vector = ned_to_enu_floats(pos)  # plain floats: no array to build at 50 Hz
    if frame != M.MAV_FRAME_LOCAL_NED:  # offsets from where the vehicle is
        pos_enu = np.add(pos_enu, st.pos_enu)  # (NaN stays NaN: not set)
    return local_setpoint(pos_enu, ned_to_enu_floats(vel), ned_to_enu_floats(acc), *yaw_fields(msg))


def decode_global_target(
    msg: Message, origin: tuple[float, float, float], home_alt_amsl: float
) -> np.ndarray | str:
    """SET_POSITION_TARGET_GLOBAL_INT as a world-ENU setpoint, or why it is refused."""
    frame = msg.coordinate_frame
    if frame not in GLOBAL_FRAMES:
        return f"frame {frame} unsupported"
    lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
    alt = msg.alt + (0.0 if frame == M.MAV_FRAME_GLOBAL_INT else home_alt_amsl)
    vectors = masked_vectors(msg, (0.0, 0.0, 0.0))
    if isinstance(vectors, str):
        return vectors
    if not (abs(lat) <= 90 and abs(lon) <= 180 and math.isfinite(alt)):
        return "has invalid coordinates"
    _, vel, acc = vectors
    pos = geodetic_to_local(lat, lon, alt, origin)
    if np.linalg.norm(pos) > MAX_POSITION:
        return "is too far from home"
    for i, bit in enumerate(_GROUPS[0][0]):
        if msg.type_mask & bit:
            pos[i] = math.nan
    return local_setpoint(pos, ned_to_enu(vel), ned_to_enu(acc), *yaw_fields(msg))


def decode_attitude_target(msg: Message) -> np.ndarray | str:
    """SET_ATTITUDE_TARGET (a quaternion or body rates, with thrust), or why it is refused."""
    mask = msg.type_mask
    if mask & AttitudeMask.THRUST or not (math.isfinite(msg.thrust) and 0.0 <= msg.thrust <= 1.0):
        return "needs a thrust between 0 and 1"
    if not mask & AttitudeMask.ATTITUDE:
        q = np.array(msg.q, dtype=float)
        if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 0.05:
            return "has no unit quaternion"
        return attitude_setpoint(quat_ned_frd_to_enu_flu(q), msg.thrust)
    rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate])
    ignored = (AttitudeMask.ROLL_RATE, AttitudeMask.PITCH_RATE, AttitudeMask.YAW_RATE)
    rates[[bool(mask & b) for b in ignored]] = 0.0
    if not np.all(np.isfinite(rates)) or np.any(np.abs(rates) > MAX_BODY_RATE):
        return "has invalid body rates"
    return rates_setpoint(rates_frd_to_flu(rates), msg.thrust)


def masked_vectors(msg: Message, xyz: tuple[float, float, float]) -> Vectors | str:
    """(pos, vel, acc) NED with ignored fields NaN, or why the message is refused."""
    mask = msg.type_mask
    values = (xyz, (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz))
    out = []
    used = False
    for group, (bits, limit) in zip(values, _GROUPS, strict=True):
        v = [math.nan, math.nan, math.nan]
        for i in range(3):
            if not mask & bits[i]:
                x = float(group[i])
                if not math.isfinite(x):
                    return "has NaN or infinite values in used fields"
                if abs(x) > limit:
                    return f"has absurd values ({abs(x):g} > {limit:g})"
                v[i] = x
                used = True
        out.append(v)
    if not used:
        return "ignores position, velocity and acceleration: invalid"
    if mask & IGNORE_FORCE and any(math.isfinite(a) for a in out[2]):
        return "asks for force: not supported"
    return out[0], out[1], out[2]


def yaw_fields(msg: Message) -> tuple[float | None, float | None]:
    """(yaw, yaw rate) world ENU of a SET_POSITION_TARGET_*, None where unset or absurd."""
    mask = msg.type_mask
    yaw = None
    rate = None
    if not mask & IGNORE_YAW and math.isfinite(msg.yaw) and abs(msg.yaw) <= MAX_YAW:
        yaw = yaw_ned_to_enu(msg.yaw)
    if (
        not mask & IGNORE_YAW_RATE
        and math.isfinite(msg.yaw_rate)
        and abs(msg.yaw_rate) < MAX_YAW_RATE
    ):
        rate = yaw_rate_ned_to_enu(msg.yaw_rate)
    return yaw, rate
