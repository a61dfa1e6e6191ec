"""The fast path packs and parses exactly as pymavlink does: the same bytes, the same message
objects, the same parser state; and leaves to pymavlink (None) what it does not take."""

from __future__ import annotations

import copy
import importlib
import math
import random
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.mavlink import fastpath
from common.mavlink.dialect import mavlink

CLASSES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)
INT_RANGES = {
    f"{sign}int{bits}_t": ((0, 2**bits - 1) if sign else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1))
    for sign in ("", "u")
    for bits in (8, 16, 32, 64)
}
F32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]
KEY = bytes(range(1, 33))


def fields(cls):
    """(name, MAVLink type, array length or 0) of each constructor argument, in order."""
    return [
        (name, kind, cls.array_lengths[cls.orders[i]])
        for i, (name, kind) in enumerate(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    ]


# -- random messages ----------------------------------------------------------------------


def scalar(kind: str):
    if kind in INT_RANGES:
        lo, hi = INT_RANGES[kind]
        return st.integers(lo, hi)
    if kind == "float":  # float32 values exactly, and doubles pymavlink rounds to float32
        return st.floats(width=32) | st.floats(-F32_MAX, F32_MAX)
    assert kind == "double"
    return st.floats()


def value(kind: str, length: int):
    if kind == "char":
        return st.binary(max_size=length)
    if length:
        return st.lists(scalar(kind), min_size=length, max_size=length)
    return scalar(kind)


def message_of(cls):
    return st.tuples(*(value(kind, n) for _, kind, n in fields(cls))).map(lambda a: cls(*a))


def zeroish(rnd: random.Random, kind: str):
    """Mostly zeros (MAVLink 2 cuts a payload's trailing zeros), else extremes, NaN, inf."""
    pick = rnd.random()
    if pick < 0.5:
        return 0
    if kind in INT_RANGES:
        lo, hi = INT_RANGES[kind]
        return rnd.choice([lo, hi, rnd.randint(lo, hi)])
    return rnd.choice([math.nan, math.inf, -math.inf, -0.0, 1e-45, rnd.uniform(-1e6, 1e6)])


def random_message(cls, rnd: random.Random, zeros: bool):
    args = []
    for _, kind, n in fields(cls):
        if kind == "char":
            text = bytes(rnd.choice(b"abcXYZ_09\x00\xff") for _ in range(rnd.randint(0, n)))
            args.append(b"" if zeros and rnd.random() < 0.7 else text)
        elif zeros:
            args.append([zeroish(rnd, kind) for _ in range(n)] if n else zeroish(rnd, kind))
        else:
            lo, hi = INT_RANGES.get(kind, (-1e9, 1e9))
            draw = rnd.randint if kind in INT_RANGES else rnd.uniform
            args.append([draw(lo, hi) for _ in range(n)] if n else draw(lo, hi))
    return cls(*args)


def all_zeros(cls):
    return cls(*(b"" if kind == "char" else [0] * n if n else 0 for _, kind, n in fields(cls)))


def sender(rnd: random.Random, signed: bool):
    mav = mavlink.MAVLink(None, rnd.randint(0, 255), rnd.randint(0, 255))
    mav.seq = rnd.randint(0, 255)
    if signed:
        mav.signing.secret_key = KEY
        mav.signing.sign_outgoing = True
        mav.signing.link_id = rnd.randint(0, 255)
        mav.signing.timestamp = rnd.randint(0, 2**48 - 2)
    return mav


# -- comparing ----------------------------------------------------------------------------


def same(a, b) -> bool:
    """Equal and of one type, NaN equal to NaN (bit for bit: -0.0 is not 0.0)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, mavlink.MAVLink_header):
        return vars(a) == vars(b)
    return bool(a == b)


def assert_same_message(a, b) -> None:
    """Every attribute alike: fields, raw chars, header, msgbuf, payload, crc, signed."""
    assert type(a) is type(b)
    assert vars(a).keys() == vars(b).keys()
    for key, x in vars(a).items():
        assert same(x, vars(b)[key]), (a.get_type(), key, x, vars(b)[key])
    assert a.get_msgbuf() == b.get_msgbuf()


def twin_of(mav):
    """A copy of parser `mav` (sharing its structs, which do not copy)."""
    shared = {id(v): v for v in vars(mav).values() if isinstance(v, struct.Struct)}
    return copy.deepcopy(mav, shared)


def state(mav) -> dict:
    """What a caller can see of a parser or packer."""
    out = {k: v for k, v in vars(mav).items() if k != "signing"}
    out["signing"] = dict(vars(mav.signing))
    return out


def check_pack(msg, mav) -> bytes:
    """fastpath.pack agrees with msg.pack on a copy of both: bytes, message, packer."""
    twin, twin_mav = copy.deepcopy(msg), twin_of(mav)
    expected = twin.pack(twin_mav)
    got = fastpath.pack(msg, mav)
    assert type(got) is bytes
    assert got == expected
    assert_same_message(msg, twin)
    assert state(mav) == state(twin_mav)
    return got


def check_parse(data: bytes, robust: bool = True) -> list:
    """fastpath.parse agrees with parse_buffer on a copy of one parser; returns the messages."""
    mav = mavlink.MAVLink(None, 9, 9)
    mav.robust_parsing = robust
    mav.total_bytes_received = 1000  # counts go on from where they are
    twin = twin_of(mav)
    expected = twin.parse_buffer(data)
    got = fastpath.parse(data, mav)
    assert got is not None
    assert expected is not None
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        assert_same_message(a, b)
    assert state(mav) == state(twin)
    return got


def assert_refused(data: bytes, mav=None) -> None:
    """None, and the parser untouched: the caller hands `data` to parse_buffer."""
    mav = mav if mav is not None else mavlink.MAVLink(None, 9, 9)
    before = state(twin_of(mav))
    assert fastpath.parse(data, mav) is None
    assert state(mav) == before


def reframe(frame: bytes, crc_extra: int, **header) -> bytes:
    """`frame` (unsigned MAVLink 2) with header fields changed, payload replaced, CRC redone."""
    fields_ = dict(
        zip(
            ("magic", "mlen", "incompat", "compat", "seq", "system", "component", "low", "high"),
            struct.unpack("<BBBBBBBHB", frame[:10]),
            strict=True,
        )
    )
    payload = header.pop("payload", frame[10:-2])
    fields_.update(header, mlen=len(payload))
    head = struct.pack("<BBBBBBBHB", *fields_.values())
    crc = mavlink.x25crc(head[1:] + payload + bytes((crc_extra,))).crc
    return head + payload + struct.pack("<H", crc)


# -- pack ---------------------------------------------------------------------------------


def test_the_crc_is_fastcrc():
    assert mavlink.x25crc is mavlink._x25crc_fast
    assert fastpath.FAST


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_pack_matches_pymavlink_for_every_message(signed):
    rnd = random.Random(23)
    for cls in CLASSES:
        for zeros in (True, True, False):
            check_pack(random_message(cls, rnd, zeros), sender(rnd, signed))
        check_pack(all_zeros(cls), sender(rnd, signed))  # a payload cut to one byte
        assert fastpath._PACK_PLANS[cls] is not None, cls.msgname  # none left to pymavlink


@settings(derandomize=True, max_examples=300, deadline=None)
@given(
    st.sampled_from(CLASSES).flatmap(message_of),
    st.integers(0, 255),
    st.integers(0, 255),
    st.integers(0, 255),
    st.booleans(),
)
def test_pack_matches_pymavlink_for_random_messages(msg, seq, system, component, signed):
    mav = mavlink.MAVLink(None, system, component)
    mav.seq = seq
    if signed:
        mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
    packet = check_pack(msg, mav)
    assert (packet[2] & mavlink.MAVLINK_IFLAG_SIGNED) == signed


def test_pack_does_not_count_seq_and_signs_with_the_next_timestamp():
    mav = mavlink.MAVLink(None, 1, 1)
    mav.seq = 7
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = KEY, True, 5
    msg = mavlink.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    a, b = fastpath.pack(msg, mav), fastpath.pack(msg, mav)
    assert mav.seq == 7 and a[4] == b[4] == 7
    assert mav.signing.timestamp == 7
    assert a[:-13] == b[:-13] and a[-13:] != b[-13:]  # the same frame, signed twice over


def test_a_value_the_wire_cannot_carry_raises_as_pymavlink_does():
    mav = mavlink.MAVLink(None, 1, 1)
    for bad in (
        mavlink.MAVLink_attitude_message(-1, 0, 0, 0, 0, 0, 0),  # uint32 below 0
        mavlink.MAVLink_attitude_message(0, 1e39, 0, 0, 0, 0, 0),  # beyond float32
        mavlink.MAVLink_hil_state_quaternion_message(0, [1, 0, 0], *[0] * 14),  # short q
    ):
        twin = copy.deepcopy(bad)
        with pytest.raises(Exception) as theirs:
            twin.pack(mav)
        with pytest.raises(type(theirs.value)):
            fastpath.pack(bad, mav)
    mav.seq = 256  # not a sequence number
    with pytest.raises(struct.error):
        fastpath.pack(mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 0, 0), mav)


def test_what_is_not_a_generated_message_goes_to_pymavlink():
    class Mine(mavlink.MAVLink_heartbeat_message):
        pass

    mav = mavlink.MAVLink(None, 1, 1)
    beat = (6, 8, 0, 0, 4, 3)
    assert fastpath.pack(Mine(*beat), mav) == mavlink.MAVLink_heartbeat_message(*beat).pack(mav)
    assert fastpath._PACK_PLANS[Mine] is None


# -- parse --------------------------------------------------------------------------------


def frames(msgs, rnd: random.Random, signed: bool = False) -> bytes:
    out = b""
    for m in msgs:
        out += m.pack(sender(rnd, signed))
    return out


@pytest.mark.parametrize("robust", [True, False], ids=["robust", "strict"])
def test_parse_matches_pymavlink_for_every_message(robust):
    rnd = random.Random(24)
    for cls in CLASSES:
        msgs = [random_message(cls, rnd, zeros) for zeros in (True, False, True)]
        check_parse(frames(msgs, rnd), robust)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(CLASSES).flatmap(message_of), min_size=1, max_size=6))
def test_parse_matches_pymavlink_for_random_datagrams(msgs):
    check_parse(frames(msgs, random.Random(len(msgs))))


def telemetry(rnd: random.Random) -> list:
    """What a vehicle sends, a datagram's worth."""
    M = mavlink
    return [
        M.MAVLink_attitude_message(1000, 0.1, -0.2, 3.0, 0.01, 0.0, -0.03),
        M.MAVLink_local_position_ned_message(1000, 1.5, -2.25, -10.0, 0.1, 0.0, 0.0),
        M.MAVLink_hil_state_quaternion_message(2, [1, 0, 0, 0], 0, 0, 0, 1, 2, 3, *[0] * 8),
        M.MAVLink_attitude_quaternion_message(1000, 0.99, 0.01, -0.02, 0.1, 0, 0, 0),
        M.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190),
        M.MAVLink_statustext_message(6, b"Takeoff detected", 0, 0),
        M.MAVLink_param_value_message(b"MPC_XY_VEL_MAX", 12.0, 9, 500, 17),
    ]


def test_parse_matches_pymavlink_on_telemetry():
    rnd = random.Random(1)
    msgs = check_parse(frames(telemetry(rnd), rnd))
    assert msgs[-1].param_id == "MPC_XY_VEL_MAX" and msgs[-1]._param_id_raw == b"MPC_XY_VEL_MAX"
    assert msgs[2].attitude_quaternion == [1.0, 0.0, 0.0, 0.0]
    assert msgs[0].roll == struct.unpack("<f", struct.pack("<f", 0.1))[0]  # float32's 0.1


def test_parse_takes_compat_flags_and_a_newer_dialects_longer_payload():
    rnd = random.Random(2)
    ack = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190)
    frame = ack.pack(sender(rnd, False))
    longer = reframe(frame, ack.crc_extra, payload=frame[10:-2] + b"\x01\x02\x03\x04" * 3)
    flagged = reframe(frame, ack.crc_extra, compat=0x81)
    got = check_parse(frame + longer + flagged)
    assert got[2].get_header().compat_flags == 0x81


def test_parse_leaves_to_pymavlink_what_is_off_the_fast_path():
    rnd = random.Random(3)
    msgs = telemetry(rnd)
    data = frames(msgs, rnd)
    first = msgs[0].pack(sender(rnd, False))
    assert_refused(b"")
    assert_refused(frames(msgs, rnd, signed=True))  # signed frames
    assert_refused(data + frames(msgs[:1], rnd, signed=True))  # one signed among them
    assert_refused(data + msgs[0].pack(sender(rnd, False), force_mavlink1=True))  # MAVLink 1
    assert_refused(data[:-1])  # cut short
    assert_refused(data + first[:11])  # a frame's start
    assert_refused(b"\x00" + data)  # garbage
    assert_refused(data + b"\x00")
    assert_refused(reframe(first, 0, low=0xFFFF, high=0xFF))  # an unknown id
    assert_refused(reframe(first, msgs[0].crc_extra, incompat=0x02))  # an unknown flag
    corrupt = bytearray(data)
    corrupt[len(first) + 12] ^= 0x01  # one bit of the second frame's payload
    assert_refused(bytes(corrupt))
    twin = mavlink.MAVLink(None, 9, 9)
    twin.robust_parsing = True
    assert [m.get_type() for m in twin.parse_buffer(bytes(corrupt))][:2] == [
        "ATTITUDE",
        "BAD_DATA",
    ]  # which pymavlink then reports, as it always has

    signing = mavlink.MAVLink(None, 9, 9)  # a parser with signing set up
    signing.signing.secret_key = KEY
    assert_refused(data, signing)
    waiting = mavlink.MAVLink(None, 9, 9)  # with half a frame in its buffer
    assert waiting.parse_buffer(first[:5]) is None
    assert_refused(data, waiting)
    calling = mavlink.MAVLink(None, 9, 9)
    calling.set_callback(lambda m: None)
    assert_refused(data, calling)


def test_the_comparison_sees_a_difference():
    """The checks above can fail: one field off, or one byte of msgbuf, is caught."""
    rnd = random.Random(4)
    data = frames(telemetry(rnd), rnd)
    got = fastpath.parse(data, mavlink.MAVLink(None, 9, 9))
    expected = mavlink.MAVLink(None, 9, 9).parse_buffer(data)
    assert got is not None and expected is not None
    got[0].roll = math.nextafter(got[0].roll, 1.0)
    with pytest.raises(AssertionError):
        assert_same_message(got[0], expected[0])
    got[1]._msgbuf[-1] ^= 1
    with pytest.raises(AssertionError):
        assert_same_message(got[1], expected[1])
    got[2].attitude_quaternion = tuple(got[2].attitude_quaternion)  # a tuple is not a list
    with pytest.raises(AssertionError):
        assert_same_message(got[2], expected[2])


# -- the self-check at import ---------------------------------------------------------------


def test_the_fast_path_finds_a_pymavlink_that_packs_otherwise(monkeypatch):
    assert fastpath._agrees_with_pymavlink()
    monkeypatch.setattr(fastpath, "_mcrf4xx", lambda data, crc: 0)  # other CRCs: other frames
    assert not fastpath._agrees_with_pymavlink()


def test_the_fast_path_finds_a_pymavlink_that_decodes_otherwise(monkeypatch):
    plan_of = fastpath._parse_plan

    def reversed_fields(msg_id):
        plan = plan_of(msg_id)
        return plan and plan._replace(arguments=lambda t: plan.arguments(t)[::-1])

    monkeypatch.setattr(fastpath, "_PARSE_PLANS", {})
    monkeypatch.setattr(fastpath, "_parse_plan", reversed_fields)
    assert not fastpath._agrees_with_pymavlink()


def test_the_fast_path_is_off_where_pymavlink_differs(monkeypatch):
    packs = mavlink.MAVLink_message._pack  # what every generated class's pack calls

    def otherwise(msg, mav, *args, **kwargs):
        return packs(msg, mav, *args, **kwargs) + b"\0"

    monkeypatch.setattr(mavlink.MAVLink_message, "_pack", otherwise)
    try:
        importlib.reload(fastpath)
        assert not fastpath.FAST
        assert not fastpath._PACK_PLANS and not fastpath._PARSE_PLANS
        msg = mavlink.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0, 0, 0)
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        assert fastpath.pack(msg, mav) == bytes(msg.pack(mav))  # pymavlink's, whatever it is
        assert fastpath.parse(b"\xfd", mav) is None
    finally:
        monkeypatch.undo()
        importlib.reload(fastpath)
    assert fastpath.FAST
