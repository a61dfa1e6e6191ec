"""Boundary values (#25): every field of a message, in turn, at the extremes of its type.

Where `tests/fuzzing.py` draws absurd values at random, this goes through them all: a float
at NaN, +-inf, the float32 extremes (the largest and the smallest number it holds) and
+-2^31; an integer at both ends of its range; a text field empty, full of 0xff bytes, or
full without its terminating NUL; each element of an array alone. `variants(msg)` gives a
valid message with one field changed at a time, for the vehicle's boundary tests
(`tests/autopilot/test_boundaries.py`) and the ground station's
(`tests/groundstation/test_telemetry_boundaries.py`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from common.mavlink.dialect import Message, mavlink
from tests.fuzzing import INT_RANGES

F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).smallest_subnormal)
FLOATS = (math.nan, math.inf, -math.inf, F32_MAX, -F32_MAX, F32_TINY, 2.0**31, -(2.0**31))
"""A float field's boundary values (all of them exact in float32)."""
DOUBLES = (math.nan, math.inf, -math.inf, float(np.finfo(np.float64).max), 2.0**63, -(2.0**63))


def extremes(kind: str, length: int) -> tuple[object, ...]:
    """The boundary values of one (scalar) field of MAVLink type `kind`; for text fields
    (`char[length]`), whole strings."""
    if kind == "float":
        return FLOATS
    if kind == "double":
        return DOUBLES
    if kind == "char":
        return (b"", b"\xff" * length, b"Z" * length)
    lo, hi = INT_RANGES[kind]
    return (lo, hi)


@dataclass(frozen=True)
class Variant:
    """A message with one field (or one element of an array field) at a boundary value."""

    field: str  # "x", or "q[2]" for an element
    value: object
    msg: Message

    def __str__(self) -> str:
        return f"{self.msg.get_type()}.{self.field}={self.value!r}"


CLASSES = {cls.msgname: cls for cls in mavlink.mavlink_map.values()}


def make(name: str, **fields: object) -> Message:
    """Message `name` with `fields`, every other field 0 (text empty, arrays of zeros)."""
    cls = CLASSES[name]
    values = []
    for fname, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = cls.array_lengths[cls.ordered_fieldnames.index(fname)]
        if fname in fields:
            values.append(fields[fname])
        elif kind == "char":
            values.append(b"")
        else:
            values.append([0] * length if length else 0)
    return cls(*values)


def copy_with(msg: Message, **changes: object) -> Message:
    """A new message of the same type: `msg`'s fields, some changed."""
    # a text field's raw bytes: pymavlink keeps them beside the decoded text
    values = [
        changes.get(name, getattr(msg, f"_{name}_raw", getattr(msg, name)))
        for name in msg.fieldnames
    ]
    return type(msg)(*values)


def variants(msg: Message, skip: tuple[str, ...] = ()) -> Iterator[Variant]:
    """`msg` with each of its fields (but `skip`) in turn at each of its boundary values."""
    cls = type(msg)
    for name in cls.fieldnames:
        if name in skip:
            continue
        kind = cls.fieldtypes[cls.fieldnames.index(name)]
        length = cls.array_lengths[cls.ordered_fieldnames.index(name)]
        if kind == "char" or not length:
            for value in extremes(kind, length):
                yield Variant(name, value, copy_with(msg, **{name: value}))
            continue
        base = list(getattr(msg, name))
        for i in range(length):
            for value in extremes(kind, 0):
                arr = list(base)
                arr[i] = value
                yield Variant(f"{name}[{i}]", value, copy_with(msg, **{name: arr}))


def pack(msg: Message, encoder: mavlink.MAVLink) -> bytes:
    """`msg` as a frame from `encoder`'s system and component."""
    return bytes(msg.pack(encoder))
