"""Telemetry logs in pymavlink's tlog format, readable by mavlogdump.py and MAVExplorer.

A tlog is a sequence of records: an 8-byte big-endian count of microseconds since the Unix
epoch, then one raw MAVLink packet. Both directions go in, as MAVProxy does; the low two bits
of the timestamp say which (0 received, 3 sent). The file is flushed whenever a record comes
`FLUSH_INTERVAL` seconds (of the writer's monotonic clock) after the last flush, by a
background thread in quiet spells, and on close, so a killed process loses at most that
much. `TlogReader` reads any tlog back (this project's, MAVProxy's, QGroundControl's),
record by record; a record cut short by a killed writer ends the log, damaged bytes are
skipped and counted.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from fastcrc.crc16 import mcrf4xx  # pymavlink's own CRC, in C

from common.mavlink.dialect import mavlink

__all__ = ["RECEIVED", "SENT", "TlogFrame", "TlogReader", "TlogRecord", "TlogWriter"]

RECEIVED, SENT = 0, 3
FLUSH_INTERVAL = 0.5
MAX_BACKLOG = 64 << 20
"""[bytes] Records kept in memory while the file refuses them (minutes of a flight)."""

log = logging.getLogger(__name__)


class TlogWriter:
    """Appends timestamped raw MAVLink packets to a file; thread-safe. `wall` (monotonic
    seconds) times the flushes; tests inject their own.

    A write that fails (a full disk, a pulled USB stick) never reaches the caller: the
    records wait in memory, up to `MAX_BACKLOG` bytes, and go to the file, in order, once it
    takes them again; `problem` says what is wrong meanwhile (logged once) and `lost`
    counts the records that did not fit in the backlog or were still in it at `close`."""

    def __init__(self, path: str | Path, wall: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # unbuffered: the backlog below is the buffer, so a failed write loses nothing
        self._file = open(self.path, "ab", buffering=0)  # noqa: SIM115 - held for the flight
        self._backlog = bytearray()
        self._sizes: deque[int] = deque()  # of the records in the backlog, oldest first
        self._lock = threading.Lock()
        self._wall = wall
        self._flushed_at = wall()
        self.records = 0
        self.lost = 0
        self.problem: str | None = None
        self._closed = threading.Event()
        self._flusher = threading.Thread(
            target=self._flush_loop, name=f"tlog {self.path.name}", daemon=True
        )
        self._flusher.start()

    def _flush_loop(self) -> None:
        while not self._closed.wait(FLUSH_INTERVAL / 2):
            if self._wall() - self._flushed_at >= FLUSH_INTERVAL:
                self.flush()

    def write(self, packet: bytes, direction: int, unix_time: float | None = None) -> None:
        """Log one packet (`direction` RECEIVED or SENT) at `unix_time` (default: now)."""
        usec = int((time.time() if unix_time is None else unix_time) * 1e6)
        record = struct.pack(">Q", (usec & ~3) | direction) + bytes(packet)
        with self._lock:
            if self._file.closed:
                return
            if len(self._backlog) + len(record) > MAX_BACKLOG:
                self.lost += 1
                return
            self._backlog += record
            self._sizes.append(len(record))
            self.records += 1
            if self._wall() - self._flushed_at >= FLUSH_INTERVAL:
                self._flush()

    def _flush(self) -> None:
        self._flushed_at = self._wall()
        while self._backlog:
            try:
                n = self._file.write(self._backlog)
            except OSError as exc:
                if self.problem is None:
                    log.warning("%s: cannot write (%s); keeping the log in memory", self.path, exc)
                self.problem = f"cannot write {self.path}: {exc.strerror or exc}"
                return
            if not n:  # took nothing and said nothing: try again at the next flush
                return
            del self._backlog[:n]
            while self._sizes and n >= self._sizes[0]:
                n -= self._sizes.popleft()
            if n:
                self._sizes[0] -= n
        if self.problem is not None:
            log.warning("%s: writing again (%d records lost so far)", self.path, self.lost)
            self.problem = None

    def flush(self) -> None:
        """Push buffered records to the file."""
        with self._lock:
            if not self._file.closed:
                self._flush()

    def close(self) -> None:
        """Flush and close (idempotent); what the file still refuses is lost, and said."""
        self._closed.set()
        with self._lock:
            if not self._file.closed:
                self._flush()
                if self._sizes:
                    self.lost += len(self._sizes)
                    log.error("%s: %d records could not be written", self.path, len(self._sizes))
                self._file.close()


MAGIC_V2, MAGIC_V1 = 0xFD, 0xFE
SIGNATURE_LEN = 13


@dataclass(frozen=True)
class TlogRecord:
    """One logged packet: when [s since the Unix epoch], which way, and the message."""

    time: float
    direction: int
    msg: mavlink.MAVLink_message


@dataclass(frozen=True, slots=True)
class TlogFrame:
    """One logged packet undecoded: when, which way, who sent it, and its bytes."""

    time: float
    direction: int
    msgid: int
    sysid: int
    compid: int
    payload: bytes
    """As on the wire (MAVLink 2 drops trailing zero bytes: pad before unpacking)."""
    raw: bytes
    """The whole packet."""


def _packet_length(header: bytes) -> int:
    """Length of the MAVLink packet whose first three bytes are `header` (0: not a packet)."""
    if header[0] == MAGIC_V2:
        signed = header[2] & mavlink.MAVLINK_IFLAG_SIGNED
        return header[1] + 12 + (SIGNATURE_LEN if signed else 0)
    if header[0] == MAGIC_V1:
        return header[1] + 8
    return 0


class TlogReader:
    """The records of a tlog, oldest first. Once iterated, `skipped_bytes` (damage between
    records), `bad_packets` (bad CRC, unknown message) and `truncated` (the last record cut
    short, as a killed writer leaves it) say what could not be read."""

    def __init__(self, source: str | Path | bytes) -> None:
        self.data = source if isinstance(source, bytes) else Path(source).read_bytes()
        self.skipped_bytes = 0
        self.bad_packets = 0
        self.truncated = False

    def __iter__(self) -> Iterator[TlogRecord]:
        parser = mavlink.MAVLink(None)
        for frame in self._packets():
            try:
                msg = parser.decode(bytearray(frame.raw))
            except (mavlink.MAVError, struct.error, TypeError, ValueError, IndexError):
                self.bad_packets += 1
            else:
                if isinstance(msg, mavlink.MAVLink_unknown):  # no CRC to check it by
                    self.bad_packets += 1
                    continue
                yield TlogRecord(frame.time, frame.direction, msg)

    def frames(self) -> Iterator[TlogFrame]:
        """The records undecoded (header fields and payload), each packet's CRC checked:
        for readers that decode only the few messages they need, fast."""
        extras = {i: bytes((c.crc_extra,)) for i, c in mavlink.mavlink_map.items()}
        for frame in self._packets():
            extra = extras.get(frame.msgid)
            raw = frame.raw
            end = (10 if raw[0] == MAGIC_V2 else 6) + len(frame.payload)
            if extra is None or mcrf4xx(extra, mcrf4xx(raw[1:end], 0xFFFF)) != (
                raw[end] | raw[end + 1] << 8
            ):
                self.bad_packets += 1  # an unknown message, or damaged
                continue
            yield frame

    def _packets(self) -> Iterator[TlogFrame]:
        """Every record whose packet is whole, CRC not yet checked."""
        data, n = self.data, len(self.data)
        i = 0
        while i < n:
            header = data[i + 8 : i + 11]
            if len(header) < 3 and (not header or header[0] in (MAGIC_V2, MAGIC_V1)):
                self.truncated = True  # the start of a record, cut short
                return
            length = _packet_length(header) if len(header) == 3 else 0
            if not length:
                i = self._skip_damage(i)
                continue
            end = i + 8 + length
            if end > n:
                self.truncated = True
                return
            (usec,) = struct.unpack(">Q", data[i : i + 8])
            raw = data[i + 8 : end]
            if raw[0] == MAGIC_V2:
                msgid = raw[7] | raw[8] << 8 | raw[9] << 16
                sysid, compid, payload = raw[5], raw[6], raw[10 : 10 + raw[1]]
            else:
                msgid, sysid, compid, payload = raw[5], raw[3], raw[4], raw[6 : 6 + raw[1]]
            yield TlogFrame((usec & ~3) * 1e-6, usec & 3, msgid, sysid, compid, payload, raw)
            i = end

    def _skip_damage(self, i: int) -> int:
        """Where the next record seems to start after damage at `i` (the first offset with a
        magic byte 8 bytes on); the bytes before it are counted as skipped."""
        data = self.data
        for j in range(i + 1, len(data) - 8):
            if data[j + 8] in (MAGIC_V2, MAGIC_V1):
                self.skipped_bytes += j - i
                return j
        self.skipped_bytes += len(data) - i
        return len(data)
