"""Bad bytes for every parser, and the rigs that feed them (#12): the MAVLink endpoint of the
simulated vehicle and of the bridge, the AscTec serial parsers, the tlog reader.

The inputs are hypothesis strategies: random datagrams, valid frames mutated, and valid
frames of the messages a vehicle handles with absurd field values (NaN, infinities, the
ends of every integer range, random text). `tests/test_fuzz.py` runs a short seeded batch
of each; `bench/fuzz_parsers.py` runs 100,000 per parser and prints the counts.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

from hypothesis import strategies as st

from asctec.packets import PACKETS, CtrlInput, Waypoint
from asctec.protocol import START, encode_frame
from autopilot.endpoint import Px4Endpoint
from common.mavlink.dialect import Message, mavlink
from common.mavlink.links import Link
from sim.backend import SimBackend
from sim.vehicle import SimVehicle
from tests.bridge.bridge_line import ModelledLine

HOME = (31.0252, 121.4337, 5.0)
SYSID = 1
HANDLED = (
    "COMMAND_LONG",
    "COMMAND_INT",
    "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "SET_ATTITUDE_TARGET",
    "SET_MODE",
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "PARAM_SET",
    "MISSION_COUNT",
    "MISSION_ITEM_INT",
    "MISSION_ITEM",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "MISSION_ACK",
    "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT",
    "TIMESYNC",
    "PING",
    "HEARTBEAT",
    "SYSTEM_TIME",
    "REQUEST_DATA_STREAM",
)
"""Messages a PX4-like vehicle acts on: the ones worth filling with absurd values."""
CLASSES = {cls.msgname: cls for cls in mavlink.mavlink_map.values()}
ENCODER = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
DECODER = mavlink.MAVLink(None)
DECODER.robust_parsing = True

ABSURD_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e38, -1e38, 3.4e38, 1e-45)
INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}


def _value(kind: str, name: str) -> st.SearchStrategy:
    """Absurd values of one scalar field of MAVLink type `kind`."""
    if name in ("target_system", "target_component"):
        return st.sampled_from((SYSID, SYSID, 0, 7) if name == "target_system" else (1, 0, 9))
    if kind in ("float", "double"):
        return st.sampled_from(ABSURD_FLOATS) | st.floats(width=32 if kind == "float" else 64)
    lo, hi = INT_RANGES.get(kind, (0, 255))
    return st.sampled_from((lo, hi, 0, 1)) | st.integers(lo, hi)


def _message(name: str) -> st.SearchStrategy[bytes]:
    """Valid frames of message `name` (right CRC), every field absurd."""
    cls = CLASSES[name]
    fields = []
    for fname in cls.fieldnames:
        kind = cls.fieldtypes[cls.fieldnames.index(fname)]
        length = cls.array_lengths[cls.ordered_fieldnames.index(fname)]
        if kind == "char":
            fields.append(st.binary(max_size=max(length, 1)))
        elif length:
            fields.append(st.lists(_value(kind, fname), min_size=length, max_size=length))
        else:
            fields.append(_value(kind, fname))
    return st.tuples(*fields).map(lambda values: bytes(cls(*values).pack(ENCODER)))


def absurd_frames() -> st.SearchStrategy[bytes]:
    """A frame of a handled message (mostly) or of any other, its fields absurd."""
    others = sorted(set(CLASSES) - set(HANDLED) - {"BAD_DATA"})
    handled = st.sampled_from(HANDLED).flatmap(_message)
    return handled | handled | handled | st.sampled_from(others).flatmap(_message)


def mutated(frames: st.SearchStrategy[bytes]) -> st.SearchStrategy[bytes]:
    """Valid frames with bytes flipped, cut, doubled or joined to noise."""

    def mutate(frame: bytes, data: st.DataObject) -> bytes:
        b = bytearray(frame) or bytearray(b"\xfd")
        how = data.draw(st.sampled_from(("flip", "cut", "noise", "double")))
        if how == "flip":
            for _ in range(data.draw(st.integers(1, 4))):
                i = data.draw(st.integers(0, len(b) - 1))
                b[i] ^= data.draw(st.integers(1, 255))
        elif how == "cut":
            b = b[: data.draw(st.integers(1, max(1, len(b) - 1)))]
        elif how == "noise":
            b = bytearray(data.draw(st.binary(max_size=40))) + b + data.draw(st.binary(max_size=40))
        else:
            b = b + b[: data.draw(st.integers(1, len(b)))]
        return bytes(b) or b"\x00"

    return st.tuples(frames, st.data()).map(lambda fd: mutate(*fd))


def datagrams() -> st.SearchStrategy[bytes]:
    """Random bytes, some starting like a MAVLink frame."""
    noise = st.binary(min_size=1, max_size=300)
    return noise | st.tuples(st.sampled_from((b"\xfd", b"\xfe")), noise).map(b"".join)


def asctec_frames() -> st.SearchStrategy[bytes]:
    """LLP frames with a right CRC: of a known packet with random contents, or of any
    descriptor and length."""
    known = st.sampled_from(PACKETS).flatmap(
        lambda p: st.binary(min_size=p.size(), max_size=p.size()).map(
            lambda data: encode_frame(p.DESCRIPTOR, data)
        )
    )
    other = st.tuples(st.integers(0, 255), st.binary(max_size=120)).map(
        lambda dd: encode_frame(*dd)
    )
    return known | known | other


def serial_inputs() -> st.SearchStrategy[bytes]:
    """What a noisy serial line from the LLP carries: frames, mutated frames, noise."""
    frames = asctec_frames()
    return frames | mutated(frames) | st.binary(min_size=1, max_size=200)


def command_inputs() -> st.SearchStrategy[bytes]:
    """What a noisy line from the host carries to the LLP: its commands (`>*>` and a letter
    or two, then random contents of the right size), mutated, and noise."""
    sizes = {b"p": 2, b"di": CtrlInput.size(), b"ws": Waypoint.size()}
    sizes |= dict.fromkeys((b"wg", b"wl", b"we", b"wh"), 0)
    commands = st.sampled_from(sorted(sizes)).flatmap(
        lambda c: st.binary(min_size=sizes[c], max_size=sizes[c]).map(lambda d: START + c + d)
    )
    return commands | mutated(commands) | st.binary(min_size=1, max_size=200)


def mavlink_inputs() -> st.SearchStrategy[bytes]:
    """The three kinds, in equal shares."""
    frames = absurd_frames()
    return datagrams() | mutated(frames) | frames


@dataclass
class EndpointRig:
    """A vehicle's PX4 endpoint on a real loopback UDP link, fed one datagram at a time and
    ticked every `tick_every` inputs by `advance` (the vehicle's 20 ms); behind the bridge,
    `line` is the serial line to its emulated LLP, which `feed_serial` adds bytes to."""

    endpoint: Px4Endpoint
    link: Link
    advance: Callable[[], None]
    line: ModelledLine | None = None
    tick_every: int = 10
    inputs: int = 0
    uncounted: int = 0
    """Inputs that moved no counter: neither a bad packet nor a message received."""
    serial_bytes: int = 0
    _sock: socket.socket = field(init=False)

    def __post_init__(self) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._to = ("127.0.0.1", self.link.local_port())

    def _counted(self) -> int:
        c = self.endpoint.counters
        return c.bad_packets + c.received

    def _next(self) -> None:
        self.inputs += 1
        if self.inputs % self.tick_every == 0:
            self.advance()

    def feed(self, data: bytes) -> None:
        """One datagram, handled as the server loop handles it."""
        before = self._counted()
        self._sock.sendto(data, self._to)
        self.endpoint.poll()
        if self._counted() == before:
            self.uncounted += 1
        self._next()

    def feed_serial(self, data: bytes) -> None:
        """Bytes on the line from the LLP, between its own frames."""
        assert self.line is not None, "a serial line is the bridge's"
        self.line.downlink += data
        self.serial_bytes += len(data)
        self._next()

    def replies(self) -> list[Message]:
        """What the endpoint sent this rig's socket since last asked (its telemetry too)."""
        out: list[Message] = []
        self._sock.setblocking(False)
        try:
            while True:
                try:
                    data = self._sock.recv(65536)
                except BlockingIOError:
                    break
                out += [m for m in DECODER.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        finally:
            self._sock.setblocking(True)
        return out

    def exchange(self, data: bytes) -> list[Message]:
        """One datagram, handled as the server loop handles it; what came back."""
        self.replies()  # what was sent before is not an answer to this
        self._sock.sendto(data, self._to)
        self.endpoint.poll()
        return self.replies()

    def answers(self) -> bool:
        """It still acts on a good command (a fresh request for AUTOPILOT_VERSION)."""
        before = self.endpoint.counters.received
        msg = mavlink.MAVLink_command_long_message(
            SYSID, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
        )
        self._sock.sendto(bytes(msg.pack(ENCODER)), self._to)
        self.endpoint.poll()
        return self.endpoint.counters.received == before + 1

    def close(self) -> None:
        self._sock.close()
        self.endpoint.close()
        if self.line is not None:
            self.line.close()


def sim_rig(seed: int = 1) -> EndpointRig:
    """The simulated vehicle's endpoint."""
    vehicle = SimVehicle(seed=seed)
    backend = SimBackend(vehicle)
    link = Link("udpin:127.0.0.1:0", SYSID, 1)
    ep = Px4Endpoint(backend, [link], sysid=SYSID, origin=HOME, now=vehicle.time)

    def advance() -> None:
        backend.advance(20)
        ep.tick()

    return EndpointRig(ep, link, advance)


def bridge_rig(seed: int = 4) -> EndpointRig:
    """The bridge's endpoint, the emulated LLP behind it on a modelled serial line."""
    line = ModelledLine(seed=seed)
    link = Link("udpin:127.0.0.1:0", SYSID, 1)
    ep = Px4Endpoint(line.backend, [link], sysid=SYSID, origin=HOME, now=line.now)

    def advance() -> None:
        line.run(0.02, each=lambda _: ep.tick())

    return EndpointRig(ep, link, advance, line)


def tlog_bytes() -> st.SearchStrategy[bytes]:
    """Tlogs of a few absurd frames each, as a writer leaves them."""
    record = st.tuples(st.integers(0, 2**64 - 1), absurd_frames()).map(
        lambda tf: tf[0].to_bytes(8, "big") + tf[1]
    )
    return st.lists(record, max_size=4).map(b"".join)
