"""The console's message log: what the vehicle said (STATUSTEXT), the acknowledgements, the
refusals, the link's events; bounded, numbered, and read incrementally by the screen."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from enum import Enum

from common.mavlink.dialect import Severity

__all__ = ["LogKind", "LogLine", "MessageLog"]

log = logging.getLogger("hummingbird.operator")

MESSAGES_KEPT = 500


class LogKind(Enum):
    """Where a line comes from."""

    VEHICLE = "vehicle"  # the vehicle's STATUSTEXT
    ACK = "ack"  # an action the vehicle accepted
    REFUSED = "refused"  # an action refused (by the vehicle or the console), a safety stop
    LINK = "link"  # the link connecting, lost, back
    INFO = "info"  # what the console did


@dataclass(frozen=True)
class LogLine:
    """One line of the message log."""

    wall: float  # time.time()
    kind: LogKind
    text: str
    severity: int = Severity.INFO


class MessageLog:
    """The last `MESSAGES_KEPT` lines, numbered from the first; thread-safe."""

    def __init__(self, kept: int = MESSAGES_KEPT) -> None:
        self._lines: deque[LogLine] = deque(maxlen=kept)
        self.count = 0
        self._lock = threading.Lock()

    def note(self, kind: LogKind, text: str, severity: int = Severity.INFO) -> None:
        """Add a line (and to the process's log)."""
        with self._lock:
            self._lines.append(LogLine(time.time(), kind, text, severity))
            self.count += 1
        log.info("%s: %s", kind.value, text)

    def since(self, count: int) -> tuple[int, list[LogLine]]:
        """The lines added after the first `count` (those still kept), and the new count."""
        with self._lock:
            new = max(0, min(self.count - count, len(self._lines)))
            return self.count, list(self._lines)[len(self._lines) - new :]
