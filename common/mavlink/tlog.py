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

import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from common.mavlink.dialect import mavlink

__all__ = ["RECEIVED", "SENT", "TlogReader", "TlogRecord", "TlogWriter"]

RECEIVED, SENT = 0, 3
FLUSH_INTERVAL = 0.5


class TlogWriter:
    """Appends timestamped raw MAVLink packets to a file; thread-safe. `wall` (monotonic
    seconds) times the flushes; tests inject their own."""

    def __init__(self, path: str | Path, wall: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 - held open for the flight
        self._lock = threading.Lock()
        self._wall = wall
        self._flushed_at = wall()
        self.records = 0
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
            self._file.write(record)
            self.records += 1
            if self._wall() - self._flushed_at >= FLUSH_INTERVAL:
                self._flush()

    def _flush(self) -> None:
        self._file.flush()
        self._flushed_at = self._wall()

    def flush(self) -> None:
        """Push buffered records to the file."""
        with self._lock:
            if not self._file.closed:
                self._flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        self._closed.set()
        with self._lock:
            if not self._file.closed:
                self._file.flush()
                self._file.close()


MAGIC_V2, MAGIC_V1 = 0xFD, 0xFE
SIGNATURE_LEN = 13


@dataclass(frozen=True)
class TlogRecord:
    """One logged packet: when [s since the Unix epoch], which way, and the message."""

    time: float
    direction: int
    msg: mavlink.MAVLink_message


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
        data, n = self.data, len(self.data)
        parser = mavlink.MAVLink(None)
        i = 0
        while i < n:
            header = data[i + 8 : i + 11]
            length = _packet_length(header) if header else 0
            if not length:
                if len(header) < 3 and (not header or header[0] in (MAGIC_V2, MAGIC_V1)):
                    self.truncated = True
                    return
                i = self._skip_damage(i)
                continue
            end = i + 8 + length
            if end > n:
                self.truncated = True
                return
            (usec,) = struct.unpack(">Q", data[i : i + 8])
            try:
                msg = parser.decode(bytearray(data[i + 8 : end]))
            except (mavlink.MAVError, struct.error, TypeError, ValueError, IndexError):
                self.bad_packets += 1
            else:
                yield TlogRecord((usec & ~3) * 1e-6, usec & 3, msg)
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
