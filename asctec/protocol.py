"""The AscTec LLP serial protocol's framing: CRC-16, frames, commands, and two stream
parsers that resynchronise after garbage and never raise.

Vehicle to host: `>*>` len(uint16 LE) descriptor data crc16(data) `<#<`, and acknowledges
`>a` X `a<`. Host to vehicle: `>*>p` mask, `>*>di` CTRL_INPUT, `>*>ws` WAYPOINT, and the
payload-less `>*>wg`, `wl`, `we`, `wh` (docs/asctec-protocol.md §1.2-1.8).
`VehicleStreamParser` is the bridge's reader, `HostStreamParser` the emulated LLP's.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import ClassVar

from asctec.packets import CtrlInput, Packet, Waypoint, by_descriptor

__all__ = [
    "START",
    "STOP",
    "Ack",
    "Command",
    "Frame",
    "HostStreamParser",
    "ParserCounters",
    "VehicleStreamParser",
    "crc16",
    "encode_ack",
    "encode_ctrl_input",
    "encode_frame",
    "encode_packet",
    "encode_poll",
    "encode_waypoint",
    "encode_waypoint_command",
]

START = b">*>"
STOP = b"<#<"
ACK_START, ACK_STOP = b">a", b"a<"
MAX_DATA = 255
"""Largest data length a frame may claim (the largest LLP struct is 92 bytes); a longer
length field is garbage, and the parser looks for the next start string."""
WAYPOINT_COMMANDS = frozenset(b"glehs")
"""Letters after `>*>w`: s upload, g goto, l launch (set home), e end (land), h home."""


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0x00FF) -> int:
    """AscTec's crc16: CCITT reflected (poly 0x8408), initial value 0x00FF, no final XOR."""
    for b in data:
        crc = (crc >> 8) ^ _TABLE[(crc ^ b) & 0xFF]
    return crc


def encode_frame(descriptor: int, data: bytes) -> bytes:
    """A vehicle-to-host frame around `data`."""
    return (
        START
        + struct.pack("<HB", len(data), descriptor)
        + data
        + struct.pack("<H", crc16(data))
        + STOP
    )


def encode_packet(packet: Packet) -> bytes:
    """The frame of a telemetry packet."""
    return encode_frame(packet.DESCRIPTOR, packet.pack())


def encode_ack(code: int) -> bytes:
    """The LLP's acknowledge, `>a` code `a<`."""
    return ACK_START + bytes([code & 0xFF]) + ACK_STOP


def encode_poll(mask: int) -> bytes:
    """`>*>p` and the 16-bit request mask (all 16 bits: the CCNY driver drops the high byte)."""
    return START + b"p" + struct.pack("<H", mask & 0xFFFF)


def encode_ctrl_input(cmd: CtrlInput) -> bytes:
    """`>*>di` and the CTRL_INPUT struct."""
    return START + b"di" + cmd.pack()


def encode_waypoint(wp: Waypoint) -> bytes:
    """`>*>ws` and the WAYPOINT struct."""
    return START + b"ws" + wp.pack()


def encode_waypoint_command(letter: str) -> bytes:
    """`>*>wg` (goto), `wl` (launch, set home), `we` (land) or `wh` (come home)."""
    if letter not in "gleh" or len(letter) != 1:
        raise ValueError(f"no waypoint command {letter!r}: use g, l, e or h")
    return START + b"w" + letter.encode()


@dataclass(frozen=True)
class Frame:
    """A framed packet from the vehicle; `packet` is None for a descriptor not known here
    or data not of its struct's length (`Packet.fits`)."""

    descriptor: int
    data: bytes
    packet: Packet | None


@dataclass(frozen=True)
class Ack:
    """An acknowledge `>a` code `a<`."""

    code: int


@dataclass(frozen=True)
class Command:
    """A host-to-vehicle command: kind "p" (value: the mask), "di" (value: CtrlInput), "ws"
    (value: Waypoint), or "wg", "wl", "we", "wh" (value None)."""

    kind: str
    value: int | CtrlInput | Waypoint | None = None


@dataclass
class ParserCounters:
    """What a parser has seen: messages, bytes skipped as garbage, bad CRCs or checksums,
    bad lengths."""

    messages: int = 0
    garbage_bytes: int = 0
    crc_errors: int = 0
    length_errors: int = 0

    @property
    def errors(self) -> int:
        """Every error so far."""
        return self.crc_errors + self.length_errors


class VehicleStreamParser:
    """Bytes from the vehicle in, Frames and Acks out; garbage skipped and counted."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.counters = ParserCounters()

    def feed(self, chunk: bytes) -> list[Frame | Ack]:
        """Everything complete in the bytes so far; the rest is kept for the next call."""
        buf = self._buf
        buf += chunk
        out: list[Frame | Ack] = []
        c = self.counters
        while True:
            i, kind = _next_start(buf)
            if not _skip_to(buf, i, c):
                return out
            if kind == "ack":
                if len(buf) < 5:
                    return out
                if buf[3:5] == ACK_STOP:
                    out.append(Ack(buf[2]))
                    c.messages += 1
                    del buf[:5]
                else:
                    c.garbage_bytes += 1
                    del buf[:1]
                continue
            if len(buf) < 6:
                return out
            n = buf[3] | buf[4] << 8
            if n > MAX_DATA:
                c.length_errors += 1
                c.garbage_bytes += 1
                del buf[:1]
                continue
            if len(buf) < n + 11:
                return out
            data = bytes(buf[6 : 6 + n])
            crc = buf[6 + n] | buf[7 + n] << 8
            if buf[8 + n : 11 + n] != STOP:
                c.length_errors += 1
                c.garbage_bytes += 1
                del buf[:1]
                continue
            if crc != crc16(data):
                c.crc_errors += 1
                c.garbage_bytes += 1
                del buf[:1]
                continue
            out.append(Frame(buf[5], data, _packet(buf[5], data, c)))
            c.messages += 1
            del buf[: n + 11]


def _packet(descriptor: int, data: bytes, c: ParserCounters) -> Packet | None:
    """The struct a frame holds; None for an unknown descriptor, or data not of its struct's
    length (counted: the descriptor byte, which the CRC does not cover, was hit)."""
    cls = by_descriptor(descriptor)
    if cls is None:
        return None
    if not cls.fits(len(data)):
        c.length_errors += 1
        return None
    return cls.unpack(data)


def _next_start(buf: bytearray) -> tuple[int, str]:
    """The first frame start (`>*>`) or acknowledge start (`>a`) in buf, or (-1, "")."""
    found = [
        (i, kind)
        for i, kind in ((buf.find(START), "frame"), (buf.find(ACK_START), "ack"))
        if i >= 0
    ]
    return min(found) if found else (-1, "")


def _skip_to(buf: bytearray, i: int, c: ParserCounters) -> bool:
    """Drop the garbage before a start at `i`; without one (i < 0), drop all but what could
    begin a start string, and say so (False)."""
    if i < 0:
        keep = _partial_start_len(buf)
        c.garbage_bytes += len(buf) - keep
        del buf[: len(buf) - keep]
        return False
    c.garbage_bytes += i
    del buf[:i]
    return True


def _partial_start_len(buf: bytearray) -> int:
    """How many trailing bytes could begin a start string."""
    if buf.endswith(b">*"):
        return 2
    if buf.endswith(b">"):
        return 1
    return 0


class HostStreamParser:
    """Bytes from the host in, Commands out; a CTRL_INPUT or waypoint with a bad checksum is
    counted (crc_errors) and dropped, as is garbage."""

    _PAYLOAD: ClassVar[dict[str, int]] = {"p": 2, "di": CtrlInput.size(), "ws": Waypoint.size()}

    def __init__(self) -> None:
        self._buf = bytearray()
        self.counters = ParserCounters()

    def feed(self, chunk: bytes) -> list[Command]:
        """Every command complete in the bytes so far."""
        buf = self._buf
        buf += chunk
        out: list[Command] = []
        c = self.counters
        while True:
            if not _skip_to(buf, buf.find(START), c):
                return out
            if len(buf) < 4:
                return out
            letter = chr(buf[3])
            if letter == "p":
                kind = "p"
            elif letter in "dw":
                if len(buf) < 5:
                    return out
                kind = letter + chr(buf[4])
                if (letter == "d" and buf[4] != ord("i")) or (
                    letter == "w" and buf[4] not in WAYPOINT_COMMANDS
                ):
                    c.garbage_bytes += 1
                    del buf[:1]
                    continue
            else:
                c.garbage_bytes += 1
                del buf[:1]
                continue
            head = 3 + len(kind)
            n = self._PAYLOAD.get(kind, 0)
            if len(buf) < head + n:
                return out
            payload = bytes(buf[head : head + n])
            if kind == "p":
                cmd = Command("p", payload[0] | payload[1] << 8)
            elif kind in ("di", "ws"):
                value = (CtrlInput if kind == "di" else Waypoint).unpack(payload)
                if not value.valid:
                    c.crc_errors += 1
                    c.garbage_bytes += 1
                    del buf[:1]
                    continue
                cmd = Command(kind, value)
            else:
                cmd = Command(kind)
            out.append(cmd)
            c.messages += 1
            del buf[: head + n]
