"""Telemetry logs in pymavlink's tlog format, readable by mavlogdump.py and MAVExplorer.

A tlog is a sequence of records: an 8-byte big-endian count of microseconds since the Unix
epoch, then one raw MAVLink packet. Both directions go in, as MAVProxy does; the low two bits
of the timestamp say which (0 received, 3 sent). A background thread flushes the file every
`FLUSH_INTERVAL` seconds of wall time, and close flushes, so a killed process loses at most
that much.
"""

from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

__all__ = ["RECEIVED", "SENT", "TlogWriter"]

RECEIVED, SENT = 0, 3
FLUSH_INTERVAL = 0.5


class TlogWriter:
    """Appends timestamped raw MAVLink packets to a file; thread-safe."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 - held open for the flight
        self._lock = threading.Lock()
        self.records = 0
        self._closed = threading.Event()
        self._flusher = threading.Thread(
            target=self._flush_loop, name=f"tlog {self.path.name}", daemon=True
        )
        self._flusher.start()

    def _flush_loop(self) -> None:
        while not self._closed.wait(FLUSH_INTERVAL):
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

    def flush(self) -> None:
        """Push buffered records to the file."""
        with self._lock:
            if not self._file.closed:
                self._file.flush()

    def close(self) -> None:
        """Flush and close (idempotent)."""
        self._closed.set()
        with self._lock:
            if not self._file.closed:
                self._file.flush()
                self._file.close()
