"""The bridge's serial link to the LLP: opening the port, reading frames in a thread,
writing commands, and every error counted.

`open_serial` turns pyserial's exceptions into one-line `BridgeError`s naming the port
(absent, busy, not a serial device). `LlpLink` keeps the latest packet of each kind with
its arrival time; the link is lost when no good frame has come for `LOST_AFTER` seconds or
`CRC_RUN` frames in a row failed their CRC, and found again after `FOUND_AFTER` seconds of
good frames. A packet with a field beyond its plausible range (`Packet.implausible`: a
climb rate of 2,000 km/s, a fix off the globe) is not kept: counted, said at most once a
second, and the one before stays the latest (the line itself is fine: it still counts as a
good frame).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar, cast

import serial

from asctec.packets import ImuCalcData, Packet
from asctec.protocol import Ack, Frame, VehicleStreamParser

__all__ = ["BridgeError", "LlpLink", "SerialCounters", "open_serial", "parse_serial_spec"]

log = logging.getLogger("hummingbird.bridge")

P = TypeVar("P", bound=Packet)

LOST_AFTER = 0.5
CRC_RUN = 5
FOUND_AFTER = 1.0
BAUDS = (9600, 19200, 38400, 57600, 115200, 230400)
REOPEN_EVERY = 1.0
"""[s] While reads fail (a USB adapter unplugged), the port is closed and opened again this
often, so that plugging it back restores the link (then a new arm is needed to command)."""


class BridgeError(Exception):
    """A problem with the bridge's serial port or its vehicle, in one line."""


def parse_serial_spec(spec: str, baud: int | None = None) -> tuple[str, int]:
    """`DEV[:BAUD]` or `socket://HOST:PORT` (then `baud` or 57600) -> (url, baud)."""
    url, rate = spec, baud
    if spec.startswith(("socket://", "rfc2217://")):
        where = spec.split("://", 1)[1].partition("/")[0].partition("?")[0]  # (?options)
        host, sep, port = where.rpartition(":")
        if not (sep and host and port.isdigit() and 0 < int(port) < 65536):
            raise BridgeError(f"serial {spec}: needs a host and a port from 1 to 65535")
    elif not spec.startswith("loop://"):
        head, sep, tail = spec.rpartition(":")
        if sep and tail.isdigit() and head:
            url, rate = head, int(tail)
    rate = rate or 57600
    if rate not in BAUDS:
        raise BridgeError(
            f"serial {spec}: baud {rate} is not one the LLP speaks ({', '.join(map(str, BAUDS))})"
        )
    return url, rate


def open_serial(url: str, baud: int) -> serial.SerialBase:
    """Open the LLP's port, 8N1, non-blocking reads with a short timeout."""
    try:
        return serial.serial_for_url(
            url,
            baudrate=baud,
            bytesize=8,
            parity="N",
            stopbits=1,
            timeout=0.01,
            write_timeout=0.5,
            exclusive=True,
        )
    except (serial.SerialException, ValueError, OSError) as exc:
        text = str(exc)
        if "Inappropriate ioctl" in text or "Errno 25" in text:
            reason = "not a serial device"
        elif "exclusively lock" in text or "Resource temporarily unavailable" in text:
            reason = "busy: another program has it open"
        elif "No such file" in text or "Errno 2" in text:
            reason = "no such device"
        elif "Permission denied" in text or "Errno 13" in text:
            reason = "permission denied (is the user in the dialout group?)"
        else:
            reason = text.splitlines()[0] if text else type(exc).__name__
        raise BridgeError(f"cannot open serial port {url}: {reason}") from None


@dataclass
class SerialCounters:
    """What went over the serial link."""

    bytes_in: int = 0
    bytes_out: int = 0
    frames: int = 0
    acks: int = 0
    commands: int = 0
    polls: int = 0
    write_errors: int = 0
    losses: int = 0
    reopens: int = 0
    implausible: int = 0  # packets with a field beyond its plausible range, dropped

    def errors(self, parser: VehicleStreamParser) -> int:
        """Every serial error: CRC and length errors, implausible packets, write errors,
        losses."""
        return parser.counters.errors + self.implausible + self.write_errors + self.losses


class LlpLink:
    """The latest packets from the LLP, read by a thread; commands written by the caller."""

    def __init__(
        self, port: serial.SerialBase, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.port = port
        self.clock = clock
        self.parser = VehicleStreamParser()
        self.counters = SerialCounters()
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()  # the loop and the watchdog both write
        self.ack_code: int | None = None  # the byte of the latest acknowledge
        self._latest: dict[type[Packet], tuple[float, Packet]] = {}
        self._last_good = -1e9
        self._good_since: float | None = None
        self._crc_run = 0
        self._crc_seen = 0
        self._said_implausible = -1e9
        self.lost = True
        self.imu_fresh = threading.Event()  # set when an IMU_CALCDATA arrives
        self._stop = threading.Event()
        self._reopen_at: float | None = None  # when reads began to fail, then the last try
        self._thread = threading.Thread(target=self._read, name="llp reader", daemon=True)
        self._thread.start()

    # -- reading ------------------------------------------------------------------------

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                chunk = self.port.read(512)
            except (serial.SerialException, OSError, TypeError, AttributeError):
                if self._stop.is_set():
                    return
                time.sleep(0.05)  # a vanished USB adapter: the health check reports it
                self._try_reopen()
                continue
            self._reopen_at = None
            if chunk:
                self.receive(chunk)

    def _try_reopen(self) -> None:
        """Close the failing port and open it again, once reads have failed for
        `REOPEN_EVERY` s (a lone read error is not an unplugged adapter), then that often,
        on the link's clock."""
        now = self.clock()
        if self._reopen_at is None:
            self._reopen_at = now
        if now - self._reopen_at < REOPEN_EVERY or self._stop.is_set():
            return
        if not hasattr(self.port, "open"):
            return
        self._reopen_at = now
        with self._write_lock:
            with contextlib.suppress(Exception):
                self.port.close()
            try:
                self.port.open()
            except (serial.SerialException, OSError, ValueError):
                return  # not back yet
        with self._lock:
            self.counters.reopens += 1
        log.warning("LLP port %s opened again after read errors", getattr(self.port, "port", ""))

    def receive(self, chunk: bytes) -> None:
        """Bytes from the port (the reader thread's; a modelled line in tests calls it)."""
        now = self.clock()
        messages = self.parser.feed(chunk)
        with self._lock:
            self.counters.bytes_in += len(chunk)
            crc = self.parser.counters.crc_errors
            if crc > self._crc_seen:
                self._crc_run += crc - self._crc_seen
                self._crc_seen = crc
            for m in messages:
                if isinstance(m, Frame):
                    self.counters.frames += 1
                    self._crc_run = 0
                    self._last_good = now
                    if self._good_since is None:
                        self._good_since = now
                    if m.packet is not None and self._plausible(m.packet, now):
                        self._latest[type(m.packet)] = (now, m.packet)
                        if isinstance(m.packet, ImuCalcData):
                            self.imu_fresh.set()
                elif isinstance(m, Ack):
                    self.counters.acks += 1
                    self.ack_code = m.code

    def _plausible(self, packet: Packet, now: float) -> bool:
        """False (counted, said at most once a second) for a packet that is no reading."""
        why = packet.implausible()
        if why is None:
            return True
        self.counters.implausible += 1
        if now - self._said_implausible >= 1.0:
            self._said_implausible = now
            log.warning("LLP packet dropped: %s (%d so far)", why, self.counters.implausible)
        return False

    def latest(self, cls: type[P]) -> tuple[float, P] | None:
        """(arrival time, packet) of the newest packet of a kind, or None."""
        with self._lock:
            got = self._latest.get(cls)
        return (got[0], cast(P, got[1])) if got is not None else None  # keyed by its class

    def check_health(self) -> bool:
        """Update and return `lost` (True: the vehicle is not heard or not understood)."""
        now = self.clock()
        with self._lock:
            silent = now - self._last_good > LOST_AFTER
            garbled = self._crc_run >= CRC_RUN
            if silent or garbled:
                self._good_since = None
                if not self.lost:
                    self.lost = True
                    self.counters.losses += 1
                    log.warning(
                        "LLP link lost: %s",
                        f"no frames for {LOST_AFTER:.1f} s"
                        if silent
                        else f"{self._crc_run} bad CRCs in a row",
                    )
                if garbled:
                    self._crc_run = 0
            elif (
                self.lost and self._good_since is not None and now - self._good_since >= FOUND_AFTER
            ):
                self.lost = False
                log.info("LLP link up")
        return self.lost

    def summary(self) -> str:
        """Every counter, in one line (for the log and the operator)."""
        with self._lock:
            n, p = self.counters, self.parser.counters
            return (
                f"{n.frames} frames, {n.acks} acks in; {n.commands} commands, {n.polls} "
                f"polls out; {p.crc_errors} CRC errors, {p.length_errors} length errors, "
                f"{p.garbage_bytes} bytes skipped, {n.implausible} implausible packets, "
                f"{n.write_errors} write errors, {n.losses} losses"
            )

    @property
    def errors(self) -> int:
        """Serial errors so far."""
        with self._lock:
            return self.counters.errors(self.parser)

    # -- writing ------------------------------------------------------------------------

    def write(self, data: bytes, kind: str) -> bool:
        """Send a command ("di"), a poll ("p") or another; False if the port refused."""
        try:
            with self._write_lock:
                self.port.write(data)
        except (serial.SerialException, OSError, serial.SerialTimeoutException):
            with self._lock:
                self.counters.write_errors += 1
            return False
        with self._lock:
            self.counters.bytes_out += len(data)
            if kind == "di":
                self.counters.commands += 1
            elif kind == "p":
                self.counters.polls += 1
        return True

    def drain(self) -> None:
        """Wait until everything written has left the port (before closing it)."""
        with contextlib.suppress(Exception), self._write_lock:
            self.port.flush()

    def close(self) -> None:
        """Stop reading and close the port."""
        self._stop.set()
        cancel = getattr(self.port, "cancel_read", None)  # POSIX ports have it, sockets not
        if cancel is not None:
            with contextlib.suppress(Exception):
                cancel()
        self._thread.join(1.0)
        with contextlib.suppress(Exception):
            self.port.close()
