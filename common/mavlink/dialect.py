"""pymavlink, set up once for MAVLink 2 and the common dialect, and the MAVLink enums this
project reads and writes as Python enums.

Import `mavlink` and `mavutil` from here, never from pymavlink directly: pymavlink picks the
protocol version from the MAVLINK20 environment variable when `mavutil` is first imported.
"""

from __future__ import annotations

import os
import sys
from enum import IntEnum, IntFlag
from typing import Any, TypeAlias

os.environ.setdefault("MAVLINK20", "1")
# mavutil loads this dialect on import (its default, "all", costs 40 ms at every start)
os.environ.setdefault("MAVLINK_DIALECT", "common")

# mavutil imports the MAVLink 1 "all" dialect for pyinstaller's sake, if it can (45 ms at
# every start, unused: it is never read); a None in sys.modules makes that import fail,
# which mavutil passes over, and is taken out again at once
sys.modules.setdefault("pymavlink.dialects.v10.all", None)  # type: ignore[arg-type]
try:
    from pymavlink import mavutil  # the environment must be set first
finally:
    if sys.modules.get("pymavlink.dialects.v10.all", ...) is None:
        del sys.modules["pymavlink.dialects.v10.all"]

mavutil.set_dialect("common")
mavlink = mavutil.mavlink

__all__ = [
    "AttitudeMask",
    "LandedState",
    "Message",
    "PositionMask",
    "Severity",
    "mavlink",
    "mavutil",
    "saturate",
]

Message: TypeAlias = Any
"""A decoded MAVLink message. pymavlink declares the fields on each message's own class;
code here reads them by name once `get_type()` has said which message it is, so to the type
checker a message is dynamic."""


_INT_RANGES = {
    f"{sign}int{bits}_t": ((0, 2**bits - 1) if sign else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1))
    for sign in ("", "u")
    for bits in (8, 16, 32, 64)
}


def saturate(msg: Message) -> Message:
    """`msg` with every integer field clamped into its type's range (in place): what a
    value beyond the wire's range is sent as, instead of the message not being sent."""
    for name, kind in zip(msg.fieldnames, msg.fieldtypes, strict=True):
        limits = _INT_RANGES.get(kind)
        if limits is None:
            continue
        lo, hi = limits
        value = getattr(msg, name)
        if isinstance(value, list | tuple):
            setattr(msg, name, [min(max(int(v), lo), hi) for v in value])
        else:
            setattr(msg, name, min(max(int(value), lo), hi))
    return msg


class Severity(IntEnum):
    """MAV_SEVERITY of a STATUSTEXT (0 the most severe)."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class LandedState(IntEnum):
    """MAV_LANDED_STATE of EXTENDED_SYS_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4

    @property
    def label(self) -> str:
        """How the operator reads it: 'on ground', 'in air', 'taking off', 'landing'."""
        return _LANDED_LABELS[self]


_LANDED_LABELS = {
    LandedState.UNDEFINED: "unknown",
    LandedState.ON_GROUND: "on ground",
    LandedState.IN_AIR: "in air",
    LandedState.TAKEOFF: "taking off",
    LandedState.LANDING: "landing",
}


class PositionMask(IntFlag):
    """POSITION_TARGET_TYPEMASK of SET_POSITION_TARGET_*: a set bit means "ignore"."""

    X = 1
    Y = 2
    Z = 4
    VX = 8
    VY = 16
    VZ = 32
    AX = 64
    AY = 128
    AZ = 256
    FORCE = 512
    YAW = 1024
    YAW_RATE = 2048


VECTOR_BITS: tuple[tuple[int, int, int], ...] = tuple(
    (int(PositionMask[f"{p}X"]), int(PositionMask[f"{p}Y"]), int(PositionMask[f"{p}Z"]))
    for p in ("", "V", "A")
)
"""The type_mask bits of position, velocity and acceleration, x y z each, as plain ints: a
message's type_mask is an int, and `int & IntFlag` builds a flag object each time (tens of
microseconds a setpoint, on the 50 Hz path of both ends)."""
IGNORE_FORCE, IGNORE_YAW, IGNORE_YAW_RATE = (
    int(PositionMask.FORCE),
    int(PositionMask.YAW),
    int(PositionMask.YAW_RATE),
)


class AttitudeMask(IntFlag):
    """ATTITUDE_TARGET_TYPEMASK of SET_ATTITUDE_TARGET: a set bit means "ignore"."""

    ROLL_RATE = 1
    PITCH_RATE = 2
    YAW_RATE = 4
    THRUST = 64
    ATTITUDE = 128
