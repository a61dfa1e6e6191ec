"""MAVLink links as pymavlink and MAVProxy users write them, opened with one-line errors.

    udpin:HOST:PORT   listen (replies go to every peer that sent valid MAVLink), e.g.
                      udpin:0.0.0.0:14550
    udpout:HOST:PORT  send to a listener, e.g. udpout:127.0.0.1:14540 (PX4 SITL's default);
                      only what that address sends is read
    tcp:HOST:PORT     connect to a TCP server;  tcpin:HOST:PORT  serve one TCP client
    DEVICE:BAUD       a serial port, e.g. /dev/ttyUSB0:57600 (also serial:DEVICE:BAUD)

A `Link` reads whatever bytes are waiting, parses every complete packet among them (a
datagram may carry several; a serial or TCP stream splits them) and counts what is garbage.

A udpin port is bound without SO_REUSEADDR, so no other program (nor a second vehicle) can
bind it too and take its traffic. Its peers, the addresses it sends to, are those that sent a
valid message from another system (a validly signed one, when the link signs): not an
unsigned RADIO_STATUS, not the vehicle's own packets sent back. At most `PEER_MAX` at once;
one quiet for `PEER_IDLE` seconds is dropped; a newcomer beyond the cap is refused and counted
(`peers_refused`). A udpout socket is connected to its address, so the kernel drops what
anybody else sends to it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import select
import socket
import stat
import threading
import time
from dataclasses import dataclass
from typing import Any

from common.mavlink import fastpath
from common.mavlink.dialect import Message, mavlink, mavutil
from common.mavlink.impair import ImpairedReceiver, ImpairedSender, Impairment
from common.mavlink.signing import ReplayTable, sign

__all__ = ["Link", "LinkError", "LinkSpec", "parse_link"]

_NET = re.compile(r"^(udpin|udpout|udp|tcp|tcpin):(.*):(\d{1,5})$")
READ_CHUNK = 65536
DATAGRAM_MAX = 1200
"""Queued packets go out together, in datagrams of at most this many bytes (under the
Ethernet MTU; every MAVLink parser handles several packets per datagram, PX4 sends so)."""
PEER_MAX = 8
"""Addresses a udpin link sends to at once."""
PEER_IDLE = 10.0
"""[s] A udpin peer that sent nothing valid for this long is no longer sent to (a ground
station sends its heartbeat every second)."""


class LinkError(ValueError):
    """A link that cannot be parsed or opened; the message says which and why, in one line.

    `usage`: the fault is in what was asked for (a port another program holds, a serial
    device that does not exist), not in the link; the command line says so by its exit."""

    def __init__(self, message: str, usage: bool = False) -> None:
        super().__init__(message)
        self.usage = usage

    def __reduce__(self) -> tuple[type, tuple[str, bool]]:
        # crosses process boundaries whole (the console's operator runs in its own process)
        return (type(self), (str(self), self.usage))


@dataclass(frozen=True)
class LinkSpec:
    """A parsed connection string."""

    kind: str  # udpin, udpout, tcp, tcpin, serial
    address: str  # host or device
    port: int  # port or baud rate

    @property
    def url(self) -> str:
        """The pymavlink device string."""
        if self.kind == "serial":
            return self.address
        return f"{self.kind}:{self.address}:{self.port}"


def parse_link(text: str) -> LinkSpec:
    """Parse a connection string, raising `LinkError` with the reason."""
    s = text.strip()
    m = _NET.match(s)
    if m:
        kind, host, port = m.group(1), m.group(2), int(m.group(3))
        kind = "udpin" if kind == "udp" else kind
        if not host:
            raise LinkError(f"{text!r}: missing host (e.g. {kind}:127.0.0.1:{port})")
        if not 0 < port < 65536 and not (port == 0 and kind in ("udpin", "tcpin")):
            raise LinkError(f"{text!r}: port {port} is out of range 1-65535")
        return LinkSpec(kind, host, port)
    if s.startswith(("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")):
        raise LinkError(f"{text!r}: expected KIND:HOST:PORT, e.g. udpin:0.0.0.0:14550")
    body = s[len("serial:") :] if s.startswith("serial:") else s
    device, sep, baud = body.rpartition(":") if ":" in body else body.rpartition(",")
    if not sep or not baud.isdigit() or not device:
        raise LinkError(
            f"{text!r}: not a link; expected udpin:/udpout:/tcp:/tcpin:HOST:PORT "
            "or DEVICE:BAUD (e.g. /dev/ttyUSB0:57600)"
        )
    if int(baud) not in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600):
        raise LinkError(f"{text!r}: unusual baud rate {baud}")
    return LinkSpec("serial", device, int(baud))


def _check_serial_device(path: str) -> None:
    """LinkError (usage) unless `path` is a character device (a file or a directory would
    be opened by pymavlink and fail in its reader thread)."""
    if not os.path.exists(path):
        raise LinkError(f"{path}: no such serial device", usage=True)
    if not stat.S_ISCHR(os.stat(path).st_mode):
        raise LinkError(f"{path}: not a serial device", usage=True)


def _bind_alone(conn: Any) -> None:
    """Bind a udpin socket again, without SO_REUSEADDR (pymavlink sets it): a second socket
    on the port fails with EADDRINUSE instead of sharing its datagrams."""
    old = conn.port
    address = old.getsockname()
    old.close()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    os.set_inheritable(sock.fileno(), False)
    conn.port = sock
    conn.fd = sock.fileno()


def _connect_to_destination(conn: Any) -> None:
    """Connect a udpout socket: the kernel then delivers only what its destination sends
    (sendto a connected UDP socket's own address still works)."""
    host, port = conn.destination_addr
    address = (socket.gethostbyname(host), port)
    conn.port.connect(address)
    conn.destination_addr = address
    conn.resolved_destination_addr = address[0]


class Link:
    """One open MAVLink connection."""

    def __init__(
        self,
        spec: LinkSpec | str,
        source_system: int,
        source_component: int,
        signing_key: bytes | None = None,
        impairment: Impairment | None = None,
        replays: ReplayTable | None = None,
    ) -> None:
        """Open `spec`; with `signing_key`, what this link's parser packs is signed and what
        it reads is accepted only if signed with the key, replays judged by `replays` (the
        end's table, shared by its links; `common.mavlink.signing`); with `impairment`, what
        it sends goes through a bad radio (`common.mavlink.impair`)."""
        self.spec = parse_link(spec) if isinstance(spec, str) else spec
        inbound_ok = self.spec.kind in ("udpout", "serial")
        if impairment is not None and impairment.both and not inbound_ok:
            raise LinkError(
                f"{self.spec.url}: impairing what comes in (both) needs a udpout or serial "
                "link (the vehicle's end of a udpin or tcp link impairs what it sends)",
                usage=True,
            )
        if self.spec.kind == "serial":
            _check_serial_device(self.spec.address)
        self.conn = self._open(source_system, source_component)
        self.source_system = source_system
        self.conn.mav.robust_parsing = True
        self.signed = signing_key is not None
        if signing_key is not None:
            sign(self.conn.mav, signing_key, replays)
        self.bad_packets = 0
        # pymavlink's udpin adds peers as it reads and sends to them all as it writes:
        # both, and the forgetting of a garbage sender, under one lock
        self._peers = threading.Lock()
        self.impaired: ImpairedSender | None = None
        self.inbound: ImpairedReceiver | None = None
        """What comes in, through the impairment too (`both`)."""
        try:
            if impairment is not None:
                self.impaired = ImpairedSender(self._write, impairment)
                if impairment.both:
                    self.inbound = ImpairedReceiver(
                        lambda: self.conn.recv(READ_CHUNK),
                        self._conn_fileno,
                        impairment.reseeded(2),
                    )
        except Exception as exc:
            self.close()
            raise LinkError(f"cannot open {self.spec.url}: {exc}") from None
        self._out: list[bytes] = []
        self._queued = 0
        self._seq = 0
        self.hold = False
        """Whether queued packets wait for `flush()` even once a datagram's worth waits
        (then split into datagrams of at most DATAGRAM_MAX bytes): for a peer in this
        process, which cannot parse while the sender runs, so that it wakes once per flush,
        not once per datagram."""
        self._alive: dict[tuple[str, int], float] = {}  # udpin peers: last valid message
        self._expired_at = time.monotonic()
        self.peers_refused = 0
        """Addresses refused as peers for want of room (`PEER_MAX`)."""

    def _open(self, source_system: int, source_component: int) -> Any:
        """The pymavlink connection of `spec`, a udpin port bound alone and a udpout socket
        connected; LinkError saying why not."""
        url = self.spec.url
        conn = None
        try:
            if self.spec.kind == "serial":
                conn = mavutil.mavlink_connection(
                    self.spec.address,
                    baud=self.spec.port,
                    source_system=source_system,
                    source_component=source_component,
                    autoreconnect=True,
                )
            else:
                conn = mavutil.mavlink_connection(
                    url, source_system=source_system, source_component=source_component
                )
            if self.spec.kind == "udpin":
                _bind_alone(conn)
            elif self.spec.kind == "udpout":
                _connect_to_destination(conn)
            return conn
        except OSError as exc:
            if conn is not None:
                with contextlib.suppress(OSError):
                    conn.close()
            if exc.errno == errno.EADDRINUSE:
                raise LinkError(
                    f"cannot open {url}: the port is in use by another program", usage=True
                ) from None
            raise LinkError(f"cannot open {url}: {exc}") from None
        except Exception as exc:  # a bad address, pyserial's SerialException and friends
            raise LinkError(f"cannot open {url}: {exc}") from None

    @property
    def name(self) -> str:
        """The connection string."""
        return self.spec.url

    def fileno(self) -> int:
        """File descriptor to wait on (select)."""
        if self.inbound is not None:
            return self.inbound.fileno()
        return self._conn_fileno()

    def _conn_fileno(self) -> int:
        port = getattr(self.conn, "port", None)
        if port is not None and hasattr(port, "fileno"):
            return int(port.fileno())
        return int(self.conn.fd)

    def local_port(self) -> int:
        """The UDP or TCP port this end is bound to (e.g. after asking for port 0)."""
        return int(self.conn.port.getsockname()[1])

    def read(self) -> list[Message]:
        """Every complete message waiting; garbage is counted in `bad_packets`, not returned.

        On a stream, a readable socket without data means the peer hung up: a TCP server
        link drops its client and waits for the next one; a TCP client link raises
        ConnectionError (the owner reconnects)."""
        out: list[Message] = []
        had_client = self.spec.kind != "tcpin" or getattr(self.conn, "port", None) is not None
        if self.spec.kind in ("tcp", "tcpin") and not select.select([self.fileno()], [], [], 0)[0]:
            return out  # nothing waiting (pymavlink cannot tell that from end of file)
        udpin = self.spec.kind == "udpin"
        for attempt in range(64):  # bounded: a flood cannot hold the caller
            data, address = self._receive(udpin)
            if not data:
                if attempt == 0 and had_client:
                    self._hung_up()
                break
            if isinstance(data, str):
                data = data.encode("latin-1")
            first = len(out)
            self._parse(data, out)
            if address is not None:
                self._hear(address, out[first:])
            if self.spec.kind.startswith("udp") and self.conn.mav.buf_len() > 0:
                self._drop_partial_frame()
            if self.spec.kind in ("serial", "tcp", "tcpin") and len(data) < READ_CHUNK:
                break
        return out

    def _receive(self, udpin: bool) -> tuple[bytes | str, tuple[str, int] | None]:
        """What is waiting, and the address it came from (a udpin's), or nothing."""
        try:
            if udpin:
                data, address = self.conn.port.recvfrom(READ_CHUNK)
                return data, address
            return (self.inbound.recv() if self.inbound else self.conn.recv(READ_CHUNK)), None
        except (BlockingIOError, InterruptedError):
            return b"", None
        except OSError:
            if self.spec.kind == "tcp" or self.inbound is not None:
                raise  # the owner reopens (a serial port's error comes through here)
            return b"", None

    def _parse(self, data: bytes, out: list[Message]) -> int:
        """Add the messages in `data` to `out`, counting garbage; returns how many."""
        before = len(out)
        mav = self.conn.mav
        msgs = fastpath.parse(data, mav)  # None: not whole plain frames; pymavlink's way
        for m in (mav.parse_buffer(data) if msgs is None else msgs) or []:
            kind = m.get_type()
            if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
                self.bad_packets += 1
            else:
                out.append(m)
        return len(out) - before

    def _hear(self, address: tuple[str, int], messages: list[Message]) -> None:
        """A udpin datagram from `address` brought `messages`: a peer if one of them admits
        it (valid, from another system, validly signed when the link signs), as room allows;
        each message knows the address it came from (`_peer`)."""
        admits = False
        for m in messages:
            m._peer = address
            admits = admits or (
                m.get_srcSystem() != self.source_system and (not self.signed or m._signed)
            )
        if not admits:
            return
        with self._peers:
            clients = self.conn.clients
            if address not in clients:
                self._expire(time.monotonic())
                if len(clients) >= PEER_MAX:
                    self.peers_refused += 1
                    return
                clients.add(address)
            self._alive[address] = time.monotonic()

    def _expire(self, now: float) -> None:
        """Drop the udpin peers quiet for `PEER_IDLE` (under `_peers`)."""
        self._expired_at = now
        for address in [a for a, t in self._alive.items() if now - t > PEER_IDLE]:
            del self._alive[address]
            self.conn.clients.discard(address)
            self.conn.clients_last_alive.pop(address, None)

    def _hung_up(self) -> None:
        if self.spec.kind == "tcp":
            raise ConnectionError(f"{self.name}: connection closed by the other end")
        if self.spec.kind == "tcpin" and getattr(self.conn, "port", None) is not None:
            with contextlib.suppress(OSError):
                self.conn.port.close()
            self.conn.port = None
            self.conn.fd = self.conn.listen.fileno()

    def _drop_partial_frame(self) -> None:
        """A datagram ended inside a frame: on UDP the rest can never come, and keeping it
        would make the parser swallow the start of the next datagram."""
        mav = self.conn.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        self.bad_packets += 1

    def next_seq(self) -> int:
        """The sequence number of the next packet sent on this link (0-255, then again):
        pymavlink counts only in `MAVLink.send`, and packets here are packed, then queued."""
        seq = self._seq
        self._seq = (seq + 1) % 256
        return seq

    def write(self, packet: bytes) -> None:
        """Send raw bytes (a packed message) now; errors on a lossy link are dropped."""
        if self.impaired is not None:
            self.impaired.send(packet)
        else:
            self._write(packet)

    def _write(self, packet: bytes) -> None:
        with self._peers, contextlib.suppress(OSError):
            if self.spec.kind == "udpin" and time.monotonic() - self._expired_at > 1.0:
                self._expire(time.monotonic())
            self.conn.write(packet)

    def queue(self, packet: bytes, to: tuple[str, int] | None = None) -> None:
        """Send a packet with the next `flush()` (or now, once a datagram's worth waits and
        the link does not `hold`);
        `to`: to that udpin peer alone (at once), if others share the link."""
        if to is not None and self.spec.kind == "udpin":
            with self._peers:
                alone = self.conn.clients == {to}
                if not alone:
                    if to in self.conn.clients:
                        with contextlib.suppress(OSError):
                            self.conn.port.sendto(packet, to)
                    return
        self._out.append(packet)
        self._queued += len(packet)
        if self._queued >= DATAGRAM_MAX and not self.hold:
            self.flush()

    def flush(self) -> None:
        """Send the queued packets, several to a datagram (one write on a stream)."""
        if not self._out:
            return
        packets, self._out = self._out, []
        self._queued = 0
        if not self.spec.kind.startswith("udp"):
            self.write(b"".join(packets))
            return
        chunk: list[bytes] = []
        size = 0
        for p in packets:
            if chunk and size + len(p) > DATAGRAM_MAX:
                self.write(b"".join(chunk))
                chunk, size = [], 0
            chunk.append(p)
            size += len(p)
        self.write(b"".join(chunk))

    def close(self) -> None:
        """Close the connection."""
        if self.impaired is not None:
            self.impaired.close()
        if self.inbound is not None:
            self.inbound.close()
        with contextlib.suppress(OSError):
            self.conn.close()
