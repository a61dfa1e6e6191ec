"""Parameter values on the wire: PARAM_VALUE and PARAM_SET carry every value in a float.

REAL32 parameters are the float itself; integers travel bytewise in it, as PX4 sends them
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE): the int32's four bytes read as a float.
"""

from __future__ import annotations

import struct

from common.mavlink.dialect import mavlink

__all__ = ["INT32", "INT_TYPES", "REAL32", "decode_value", "encode_value"]

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT_TYPES = frozenset(
    {
        mavlink.MAV_PARAM_TYPE_UINT8,
        mavlink.MAV_PARAM_TYPE_INT8,
        mavlink.MAV_PARAM_TYPE_UINT16,
        mavlink.MAV_PARAM_TYPE_INT16,
        mavlink.MAV_PARAM_TYPE_UINT32,
        INT32,
    }
)
"""Parameter types whose values travel bytewise."""


def encode_value(value: float, param_type: int) -> float:
    """The float carried in PARAM_VALUE.param_value or PARAM_SET.param_value."""
    if param_type == REAL32:
        return float(value)
    (raw,) = struct.unpack("<f", struct.pack("<i", int(value)))
    return float(raw)


def decode_value(raw: float, param_type: int) -> float | int:
    """The value a PARAM_SET or PARAM_VALUE carries."""
    if param_type == REAL32:
        return float(raw)
    (value,) = struct.unpack("<i", struct.pack("<f", raw))
    return int(value)
