"""The AscTec LLP codec: the protocol notes' worked examples byte for byte, round trips of
every packet, and parsers that resynchronise and never raise (seeded, bounded fuzzing)."""

from __future__ import annotations

import struct
from dataclasses import fields

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asctec.packets import (
    PACKETS,
    CtrlInput,
    ImuCalcData,
    LLStatus,
    Packet,
    RcData,
    Waypoint,
)
from asctec.protocol import (
    Ack,
    Command,
    Frame,
    HostStreamParser,
    VehicleStreamParser,
    crc16,
    encode_ack,
    encode_ctrl_input,
    encode_frame,
    encode_packet,
    encode_poll,
    encode_waypoint,
    encode_waypoint_command,
)

FUZZ = settings(max_examples=300, deadline=None, derandomize=True)


def hexbytes(s: str) -> bytes:
    return bytes.fromhex(s.replace(" ", ""))


# -- the worked examples of docs/asctec-protocol.md §1.3-1.4 -----------------------


def test_crc_check_value():
    assert crc16(b"123456789") == 0x9DB8
    assert crc16(b"123456789", 0xFFFF) == 0x6F91  # CRC-16/MCRF4XX: the same algorithm


def test_ll_status_frame():
    status = LLStatus(11900, 0, 0, 1000, 1, 0, 1, 1, 0x0021, 120)
    assert status.pack() == hexbytes("7c 2e 00 00 00 00 e8 03 01 00 01 01 21 00 78 00")
    assert crc16(status.pack()) == 0xD958
    assert encode_packet(status) == hexbytes(
        "3e 2a 3e 10 00 02 7c 2e 00 00 00 00 e8 03 01 00 01 01 21 00 78 00 58 d9 3c 23 3c"
    )


def test_poll_frame_carries_all_sixteen_bits():
    assert encode_poll(0x0005) == hexbytes("3e 2a 3e 70 05 00")
    assert encode_poll(0x0305) == hexbytes("3e 2a 3e 70 05 03")  # not CCNY's truncated mask


def test_ctrl_input_frames():
    toggle = CtrlInput.make(0, 0, -2047, 0, 0x0C)
    assert toggle.chksum & 0xFFFF == 0xA2B7
    assert encode_ctrl_input(toggle) == hexbytes(
        "3e 2a 3e 64 69 00 00 00 00 01 f8 00 00 0c 00 b7 a2"
    )
    cmd = CtrlInput.make(100, -200, 0, 2000, 0x0F)
    assert encode_ctrl_input(cmd) == hexbytes("3e 2a 3e 64 69 64 00 38 ff 00 00 d0 07 0f 00 25 b2")
    assert cmd.valid and not CtrlInput(100, -200, 0, 2000, 0x0F, 0).valid


def test_waypoint_frame():
    wp = Waypoint(
        wp_number=1,
        properties=0x17,
        max_speed=100,
        time=400,
        pos_acc=3000,
        x=113647430,
        y=480950480,
        yaw=90000,
        height=10000,
    ).with_checksum()
    assert wp.chksum & 0xFFFF == 0x1724 and wp.valid
    assert encode_waypoint(wp) == hexbytes(
        "3e 2a 3e 77 73 01 00 00 00 17 64 90 01 b8 0b 24 17 46 1f c6 06 d0 b8 aa 1c 90 5f"
        " 01 00 10 27 00 00"
    )


def test_struct_sizes_are_the_llps():
    sizes = {p.__name__: p.size() for p in PACKETS}
    assert sizes == {
        "LLStatus": 16,
        "ImuRawData": 28,
        "ImuCalcData": 92,
        "RcData": 34,
        "ControllerOutput": 16,
        "GpsData": 44,
        "CurrentWay": 12,
        "GpsDataAdvanced": 60,
    }
    assert CtrlInput.size() == 12 and Waypoint.size() == 28


def test_imu_calcdata_offsets():
    """Height is at offset 76 and height_reference at 88 (§1.6)."""
    data = ImuCalcData(height=1234, height_reference=-5678, angle_yaw=90000).pack()
    assert struct.unpack_from("<i", data, 76)[0] == 1234
    assert struct.unpack_from("<i", data, 88)[0] == -5678
    assert struct.unpack_from("<i", data, 8)[0] == 90000


# -- round trips --------------------------------------------------------------------------

_RANGES = {
    "b": (-128, 127),
    "B": (0, 255),
    "h": (-32768, 32767),
    "H": (0, 65535),
    "i": (-(2**31), 2**31 - 1),
    "I": (0, 2**32 - 1),
}


def packet_strategy(cls: type[Packet]) -> st.SearchStrategy[Packet]:
    codes = [c for c in cls.LAYOUT.lstrip("<") if c != "x"]
    assert len(codes) == len(fields(cls))
    return st.builds(cls, *(st.integers(*_RANGES[c]) for c in codes))


any_packet = st.one_of(*(packet_strategy(p) for p in PACKETS))


@FUZZ
@given(any_packet)
def test_every_packet_round_trips_through_a_frame(packet):
    frames = VehicleStreamParser().feed(encode_packet(packet))
    assert frames == [Frame(packet.DESCRIPTOR, packet.pack(), packet)]


@FUZZ
@given(packet_strategy(CtrlInput), packet_strategy(Waypoint), st.integers(0, 0xFFFF))
def test_commands_round_trip(ctrl, wp, mask):
    ctrl = CtrlInput.make(ctrl.pitch, ctrl.roll, ctrl.yaw, ctrl.thrust, ctrl.ctrl)
    wp = wp.with_checksum()
    stream = (
        encode_poll(mask)
        + encode_ctrl_input(ctrl)
        + encode_waypoint(wp)
        + b"".join(encode_waypoint_command(x) for x in "gleh")
    )
    got = HostStreamParser().feed(stream)
    assert got == [
        Command("p", mask),
        Command("di", ctrl),
        Command("ws", wp),
        Command("wg"),
        Command("wl"),
        Command("we"),
        Command("wh"),
    ]


def test_out_of_range_field_is_a_clear_error():
    with pytest.raises(ValueError, match="LLStatus"):
        LLStatus(flying=300).pack()


def test_rc_data_reads_its_padded_length_and_the_unpadded_one():
    rc = RcData(out4=4000, lock=1)
    assert RcData.unpack(rc.pack()[:33] + b"\0\0\0") == rc  # 36 bytes (old APCS padding)
    frames = VehicleStreamParser().feed(encode_frame(RcData.DESCRIPTOR, rc.pack()[:33]))
    assert frames[0].packet is None and frames[0].data == rc.pack()[:33]  # too short: raw


def test_a_frame_whose_descriptor_was_hit_is_not_read_as_another_struct():
    # the CRC covers the data only: IMU_CALCDATA (92 bytes) with its descriptor 0x03 arriving
    # as 0x02 must not become an LL_STATUS built from attitude bytes (motors off, 0 V)
    frame = bytearray(encode_packet(ImuCalcData(angle_nick=-2100, angle_roll=800)))
    frame[5] ^= 0x01
    parser = VehicleStreamParser()
    (out,) = parser.feed(bytes(frame))
    assert isinstance(out, Frame) and out.descriptor == LLStatus.DESCRIPTOR
    assert out.packet is None and parser.counters.length_errors == 1
    rc = RcData(out4=4000, lock=1)
    (padded,) = parser.feed(encode_frame(RcData.DESCRIPTOR, rc.pack()[:33] + b"\0\0\0"))
    assert isinstance(padded, Frame) and padded.packet == rc  # 36 bytes: old APCS padding


# -- resynchronisation --------------------------------------------------------------------


def test_garbage_split_frames_and_bad_crcs():
    good = [LLStatus(flying=1), ImuCalcData(height=1500), LLStatus(up_time=7)]
    wire = [encode_packet(p) for p in good]
    corrupt = bytearray(wire[1])
    corrupt[20] ^= 0xFF
    stream = (
        b"\x00>*>garbage>"
        + wire[0]
        + bytes(corrupt)
        + b">*"
        + wire[1]
        + encode_ack(0x17)
        + b"noise"
        + wire[2]
    )
    parser = VehicleStreamParser()
    out = []
    for i in range(0, len(stream), 7):  # arrives in pieces
        out += parser.feed(stream[i : i + 7])
    assert [m.packet if isinstance(m, Frame) else m for m in out] == [
        good[0],
        good[1],
        Ack(0x17),
        good[2],
    ]
    assert parser.counters.crc_errors == 1
    assert parser.counters.garbage_bytes > 0


def test_a_huge_length_field_does_not_swallow_what_follows():
    parser = VehicleStreamParser()
    out = parser.feed(b">*>\xff\xff\x02" + encode_packet(LLStatus(flying=1)))
    assert [m.packet for m in out] == [LLStatus(flying=1)]
    assert parser.counters.length_errors == 1


def test_host_parser_drops_bad_checksums_and_unknown_letters():
    bad = bytearray(encode_ctrl_input(CtrlInput.make(1, 2, 3, 4, 15)))
    bad[-1] ^= 1
    good = CtrlInput.make(5, 6, 7, 8, 15)
    parser = HostStreamParser()
    out = parser.feed(bytes(bad) + b">*>zz>*>dx" + encode_ctrl_input(good) + b">*>w")
    out += parser.feed(b"e")
    assert out == [Command("di", good), Command("we")]
    assert parser.counters.crc_errors == 1


@FUZZ
@given(st.binary(max_size=400), st.lists(any_packet, max_size=4), st.randoms())
def test_vehicle_parser_never_raises_and_finds_every_frame(noise, packets, rnd):
    # garbage, then good frames, each preceded by garbage without a start string in it
    clean_noise = noise.replace(b">", b"")
    stream = (
        noise
        + b"".join(clean_noise[: rnd.randrange(0, 20)] + encode_packet(p) for p in packets)
        + bytes(300)
    )  # flushes a false start
    parser = VehicleStreamParser()
    out = []
    i = 0
    while i < len(stream):
        n = rnd.randrange(1, 64)
        out += parser.feed(stream[i : i + n])
        i += n
    frames = [m.packet for m in out if isinstance(m, Frame)]
    assert frames[len(frames) - len(packets) :] == packets


@FUZZ
@given(st.binary(max_size=600))
def test_host_parser_never_raises(noise):
    parser = HostStreamParser()
    for i in range(0, len(noise), 13):
        for cmd in parser.feed(noise[i : i + 13]):
            assert cmd.kind in ("p", "di", "ws", "wg", "wl", "we", "wh")
