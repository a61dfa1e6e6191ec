"""The messages of a tlog an analysis reads, decoded as fast as their number asks: the many
(50 Hz telemetry, the streamed setpoints, the ground truth) unpacked straight from their
bytes into named tuples, the few by pymavlink."""

from __future__ import annotations

import struct
from collections import namedtuple
from collections.abc import Iterator
from typing import Any

from common.mavlink.dialect import Message, mavlink
from common.mavlink.tlog import TlogFrame, TlogReader

__all__ = ["DECODED", "FAST", "log_messages"]

FAST = (
    "HEARTBEAT",
    "ATTITUDE",
    "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT",
    "SET_POSITION_TARGET_LOCAL_NED",
    "POSITION_TARGET_LOCAL_NED",
    "HIL_STATE_QUATERNION",
)
"""The many messages, unpacked here straight from their bytes (no strings; an array field's
items each by its own name: `attitude_quaternion0` ...)."""
DECODED = ("ATTITUDE_TARGET", "HIGHRES_IMU", "STATUSTEXT", "PARAM_VALUE")
"""The others an analysis reads, decoded by pymavlink."""


def log_messages(reader: TlogReader) -> Iterator[tuple[str, TlogFrame, Message | None]]:
    """(message name, frame, message or None when not wanted) of every good record: the
    wanted few decoded, quickly where they are many (a 10-minute log holds 100,000)."""
    parser = mavlink.MAVLink(None)
    fast: dict[int, tuple[str, Any, Any]] = {}
    for name in FAST:
        cls = getattr(mavlink, f"MAVLink_{name.lower()}_message")
        names = [
            f"{field}{i}" if n else field
            for field, n in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)
            for i in range(max(n, 1))
        ]
        fast[cls.id] = (name, cls.unpacker, namedtuple(name.lower(), names))
    slow = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): name for name in DECODED}
    for frame in reader.frames():
        hit = fast.get(frame.msgid)
        if hit is not None:
            kind, unpacker, record = hit
            payload = frame.payload.ljust(unpacker.size, b"\0")  # MAVLink 2 trims zeros
            yield kind, frame, record._make(unpacker.unpack(payload[: unpacker.size]))
        elif frame.msgid in slow:
            try:
                msg = parser.decode(bytearray(frame.raw))
            except (mavlink.MAVError, struct.error, TypeError, ValueError, IndexError):
                reader.bad_packets += 1
                continue
            yield slow[frame.msgid], frame, msg
        else:
            yield "", frame, None
