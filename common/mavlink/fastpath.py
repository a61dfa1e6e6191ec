"""A faster pack and parse of MAVLink 2 frames for the hot telemetry and setpoint path,
byte for byte what pymavlink does, with pymavlink kept for everything else.

Both work from pymavlink's own generated classes (their `unpacker` struct, `id`,
`crc_extra`, `ordered_fieldnames`, `orders`, `lengths`), never from a field layout typed here,
and CRC with fastcrc as pymavlink's fast `x25crc` does. What they skip is pymavlink's
per-byte-stream bookkeeping: `pack` builds the frame in a few C calls, `parse` walks a
buffer of whole frames at once instead of one `parse_char` round each.

    packet = fastpath.pack(msg, mav)          # == msg.pack(mav), same state left on msg
    msgs = fastpath.parse(data, mav)          # == mav.parse_buffer(data), or None:
    if msgs is None:                          # not on the fast path; pymavlink decides
        msgs = mav.parse_buffer(data)
"""

from __future__ import annotations

import logging
import struct
from collections.abc import Callable
from operator import attrgetter, itemgetter
from typing import Any, NamedTuple, cast

from common.mavlink.dialect import Message, mavlink

__all__ = ["FAST", "pack", "parse"]

# fastcrc's CRC; None without fastcrc or before pymavlink 2.4.48 (which has neither name),
# and then FAST is off and it is never called
_mcrf4xx = cast("Callable[[Any, int], int]", getattr(mavlink, "mcrf4xx", None))
FAST = (
    _mcrf4xx is not None
    and mavlink.x25crc is getattr(mavlink, "_x25crc_fast", None)
    and float(mavlink.WIRE_PROTOCOL_VERSION) == 2.0
)
"""Whether the fast path is on: fastcrc is what pymavlink's `x25crc` uses, the dialect
speaks MAVLink 2, and this pymavlink packs and parses the hot messages as the fast path does
(`_agrees_with_pymavlink`, at import). Without, `pack` is `msg.pack` and `parse` always
None."""

_MAGIC = mavlink.PROTOCOL_MARKER_V2
_HEADER = struct.Struct("<BBBBBBBHB")  # MAVLink_header.pack's, and MAVLink.mav20_unpacker's
_CRC = struct.Struct("<H")
_FRAME_MIN = mavlink.HEADER_LEN_V2 + 2
_Header = mavlink.MAVLink_header
_MAVLink = mavlink.MAVLink


class _PackPlan(NamedTuple):
    payload: Callable[[Message], bytes]
    crc_extra: bytes


class _ParsePlan(NamedTuple):
    cls: Callable[..., Message]
    unpacker: struct.Struct
    zeros: bytes  # the unpacker's size in zeros: what a truncated payload is padded with
    arguments: Callable[[tuple[Any, ...]], list[Any]]
    crc_extra: bytes


_PACK_PLANS: dict[type, _PackPlan | None] = {}
_PARSE_PLANS: dict[int, _ParsePlan | None] = {}


def _generated(cls: type) -> bool:
    """`cls` is one of the dialect's own message classes (not a subclass, not BAD_DATA)."""
    return mavlink.mavlink_map.get(getattr(cls, "id", None)) is cls


def _pack_plan(cls: Any) -> _PackPlan | None:
    """How `cls.pack` builds its payload, read off the class; None to leave it to pymavlink."""
    if not _generated(cls):
        return None
    # the generated pack passes the wire-ordered fields, a char field by its raw bytes
    # (`_param_id_raw`: the attribute is the str the constructor decoded), an array
    # element by element
    used = set(getattr(getattr(cls.pack, "__code__", None), "co_names", ()))
    attrs = []
    for name in cls.ordered_fieldnames:
        raw = f"_{name}_raw"
        attrs.append(raw if raw in used else name)
    if not used.issuperset(attrs):
        return None  # a pack this does not know how to read: pymavlink's own
    lengths: list[int] = list(cls.lengths)
    unpacker: struct.Struct = cls.unpacker
    if len(unpacker.unpack(bytes(unpacker.size))) != sum(lengths):
        return None
    get = attrgetter(*attrs)
    to_bytes = unpacker.pack
    payload: Callable[[Message], bytes]
    if len(attrs) == 1 and lengths[0] == 1:
        payload = lambda msg: to_bytes(get(msg))  # noqa: E731 (attrgetter of one: no tuple)
    elif len(attrs) == 1:
        n = lengths[0]
        payload = lambda msg: to_bytes(*get(msg)[:n])  # noqa: E731
    elif all(n == 1 for n in lengths):
        payload = lambda msg: to_bytes(*get(msg))  # noqa: E731
    else:
        # an array goes as its first n elements, as the generated pack's x[0], ..., x[n - 1]
        # (a shorter one fails here too, and pymavlink then raises its own error); spliced
        # in from the last, so that the earlier ones' places stay put
        arrays = tuple((k, n) for k, n in reversed(list(enumerate(lengths))) if n > 1)

        def payload(msg: Message) -> bytes:
            args = list(get(msg))
            for k, n in arrays:
                args[k : k + 1] = args[k][:n]
            return to_bytes(*args)

    return _PackPlan(payload, bytes((cls.crc_extra,)))


def pack(msg: Message, mav: Any) -> bytes:
    """`msg.pack(mav)`: the same bytes, and the same `_header`, `_payload`, `_crc` and
    `_msgbuf` left on `msg` (and, signing, `mav.signing.timestamp` moved on by one). Like
    pymavlink's, it does not count `mav.seq` on (`MAVLink.send` does)."""
    cls = type(msg)
    try:
        plan = _PACK_PLANS[cls]
    except KeyError:
        plan = _PACK_PLANS[cls] = _pack_plan(cls) if FAST else None
    if plan is None:
        return bytes(msg.pack(mav))
    try:
        payload = plan.payload(msg)
        msg_id = msg._header.msgId
        signed = bool(mav.signing.sign_outgoing)
        seq, system, component = mav.seq, mav.srcSystem, mav.srcComponent
        # MAVLink 2 drops a payload's trailing zeros, keeping one byte at least
        body = payload.rstrip(b"\0") or payload[:1]
        flags = mavlink.MAVLINK_IFLAG_SIGNED if signed else 0
        head = _HEADER.pack(
            _MAGIC, len(body), flags, 0, seq, system, component, msg_id & 0xFFFF, msg_id >> 16
        )
    except Exception:
        # a value the wire cannot carry: pymavlink raises its own error (struct.error,
        # IndexError), which callers catch (autopilot's saturate-and-retry)
        return bytes(msg.pack(mav))
    frame = head + body
    crc: int = _mcrf4xx(plan.crc_extra, _mcrf4xx(frame[1:], 0xFFFF))
    frame += _CRC.pack(crc)
    msg._payload = body
    msg._header = _Header(msg_id, flags, 0, len(body), seq, system, component)
    msg._crc = crc
    msg._msgbuf = bytearray(frame)
    if signed:
        msg.sign_packet(mav)  # pymavlink's own signing, on _msgbuf
        return bytes(msg._msgbuf)
    return frame


def _parse_plan(msg_id: int) -> _ParsePlan | None:
    """How `MAVLink.decode` turns message `msg_id`'s payload into constructor arguments."""
    cls = mavlink.mavlink_map.get(msg_id)
    if cls is None:
        return None  # pymavlink's MAVLink_unknown
    unpacker: struct.Struct = cls.unpacker
    orders: list[int] = list(cls.orders)
    lengths: list[int] = list(cls.lengths)
    sample = unpacker.unpack(bytes(unpacker.size))
    if len(sample) != sum(lengths) or len(orders) != len(lengths):
        return None
    # decode: field i (constructor order) is wire field orders[i], an array (but a char
    # array: one bytes) a list, every bytes with its trailing NULs stripped
    starts = [sum(lengths[:order]) for order in orders]
    picks = [(start, lengths[order]) for start, order in zip(starts, orders, strict=True)]
    texts = tuple(i for i, (start, _) in enumerate(picks) if isinstance(sample[start], bytes))
    arguments: Callable[[tuple[Any, ...]], list[Any]]
    pick: Callable[[tuple[Any, ...]], list[Any]]
    if all(n == 1 for _, n in picks):
        if len(starts) == 1:
            (only,) = starts
            pick = lambda t: [t[only]]  # noqa: E731 (itemgetter of one: no tuple)
        else:
            get = itemgetter(*starts)
            pick = lambda t: list(get(t))  # noqa: E731
    else:
        shape = tuple(picks)

        def pick(t: tuple[Any, ...]) -> list[Any]:
            return [
                t[start] if n == 1 or isinstance(t[start], bytes) else list(t[start : start + n])
                for start, n in shape
            ]

    if texts:

        def arguments(t: tuple[Any, ...]) -> list[Any]:
            values = pick(t)
            for i in texts:
                values[i] = values[i].rstrip(b"\x00")
            return values

    else:
        arguments = pick
    zeros = bytes(unpacker.size)
    return _ParsePlan(cls, unpacker, zeros, arguments, bytes((cls.crc_extra,)))


def parse(data: bytes | bytearray, mav: Any) -> list[Message] | None:
    """The messages `mav.parse_buffer(data)` returns for `data`, a buffer of whole unsigned
    MAVLink 2 frames of known messages (a UDP datagram), with the same effects on `mav`
    (received bytes and packets counted, its buffer left empty); None, touching nothing,
    for anything else: the caller then hands `data` to `mav.parse_buffer` itself.

    Off the fast path: a parser with bytes waiting in its buffer, a callback, or signing set
    up; in `data`, a signed frame or other incompat flags, MAVLink 1, garbage, a bad CRC,
    an unknown id, a frame cut short, or nothing at all."""
    if (
        not FAST
        or type(mav) is not _MAVLink
        or len(mav.buf) != mav.buf_index
        or mav.callback is not None
        or mav.signing.secret_key is not None
        or not isinstance(data, bytes | bytearray)
    ):
        return None
    buf = bytearray(data)  # decode's msgbuf is a bytearray, a slice of the parser's buffer
    view = memoryview(buf)
    size = len(buf)
    crc16 = _mcrf4xx
    plans = _PARSE_PLANS
    unpack_header = _HEADER.unpack_from
    out: list[Message] = []
    i = 0
    while i < size:
        if size - i < _FRAME_MIN or buf[i] != _MAGIC:
            return None
        _, mlen, incompat, compat, seq, system, component, low, high = unpack_header(buf, i)
        end = i + mlen + _FRAME_MIN
        if incompat or end > size:
            return None
        msg_id = low | high << 16
        try:
            plan = plans[msg_id]
        except KeyError:
            plan = plans[msg_id] = _parse_plan(msg_id)
        if plan is None:
            return None
        crc = buf[end - 2] | buf[end - 1] << 8
        if crc != crc16(plan.crc_extra, crc16(view[i + 1 : end - 2], 0xFFFF)):
            return None
        # a payload cut short by MAVLink 2's trailing-zero rule is padded back, one longer
        # than the message (a newer dialect's extensions) cut to it
        if mlen >= len(plan.zeros):
            values = plan.unpacker.unpack_from(buf, i + 10)  # 10: the header
        else:
            values = plan.unpacker.unpack(buf[i + 10 : end - 2] + plan.zeros[mlen:])
        try:
            m = plan.cls(*plan.arguments(values))
        except Exception:
            return None  # pymavlink's "Unable to instantiate": its error, its way
        msgbuf = buf[i:end]
        m._signed = False
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-2]  # (sic: pymavlink's, from MAVLink 1's header length)
        m._crc = crc
        m._header = _Header(msg_id, incompat, compat, mlen, seq, system, component)
        out.append(m)
        i = end
    if not out:
        return None
    # what parse_char leaves after the last whole frame of a buffer
    mav.total_bytes_received += size
    mav.total_packets_received += len(out)
    mav.have_prefix_error = False
    mav.expected_length = _FRAME_MIN
    mav.buf = bytearray()
    mav.buf_index = 0
    return out


def _probes() -> list[Message]:
    """One message of each kind the flights send at 50 Hz, and two with text and arrays."""
    m = mavlink
    return [
        m.MAVLink_attitude_message(1234, 0.1, -0.2, 3.0, 0.01, -0.02, 0.0),
        m.MAVLink_set_position_target_local_ned_message(
            5678, 1, 1, m.MAV_FRAME_LOCAL_NED, 0x0DF8, 1.5, -2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0
        ),
        m.MAVLink_hil_state_quaternion_message(
            9, [1.0, 0.0, 0.0, 0.0], 0.1, 0, 0, 311, 1214, 50, 10, -20, 0, 1000, 1000, 0, 9, -981
        ),
        m.MAVLink_heartbeat_message(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, 0x81, 0, 4, 3),
        m.MAVLink_statustext_message(m.MAV_SEVERITY_INFO, b"Takeoff detected", 0, 0),
    ]


def _agrees_with_pymavlink() -> bool:
    """Whether this pymavlink's frames and messages are the fast path's, byte and field for
    field, on `_probes`: a pymavlink other than the one tested may differ."""
    try:
        for ours, theirs in zip(_probes(), _probes(), strict=True):
            mav = _MAVLink(None, srcSystem=1, srcComponent=1)
            mav.seq = 7
            frame = pack(ours, mav)
            if frame != bytes(theirs.pack(mav)):
                return False
            fast = parse(frame, _MAVLink(None))
            slow = _MAVLink(None).parse_buffer(frame)
            if fast is None or slow is None or len(fast) != 1 or len(slow) != 1:
                return False
            if fast[0].to_dict() != slow[0].to_dict() or fast[0].get_msgbuf() != frame:
                return False
    except Exception:  # a pymavlink whose classes are built otherwise
        return False
    return True


if FAST and not _agrees_with_pymavlink():
    FAST = False
    _PACK_PLANS.clear()
    _PARSE_PLANS.clear()
    logging.getLogger("hummingbird.link").warning(
        "this pymavlink does not pack or parse as the MAVLink fast path does: it is off"
    )
