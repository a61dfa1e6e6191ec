"""The console's flight log: a `FlightLog` opened as the vehicle arms and closed as it
disarms (with a mission's result, once the mission has one) or as the console closes.

Its summary names the vehicle, the speed, the parameters read and the mission flown
(`describe`); the tlog takes every message of the link while it is open.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from common.mavlink.dialect import Severity
from groundstation.console.context import ConsoleContext
from groundstation.console.message_log import LogKind
from groundstation.flight.flight_log import FlightLog
from groundstation.flight.result import FlightResult
from groundstation.flight.session import Session

__all__ = ["FlightRecord"]


class FlightRecord:
    """The flights of one console, each in a directory under `log_dir` (None: no logs);
    `describe()` gives the summary's fields as a flight starts."""

    def __init__(
        self,
        ctx: ConsoleContext,
        log_dir: Path | None,
        describe: Callable[[], dict[str, Any]],
    ) -> None:
        self.ctx = ctx
        self.log_dir = log_dir
        self.describe = describe
        self.log: FlightLog | None = None
        """The flight being logged."""
        self.armed_at: float | None = None
        """When the vehicle armed (the flight clock), None while disarmed."""
        self.pending: FlightResult | None = None
        """A mission's result, for the log that ends when the vehicle disarms."""

    def watch(self, session: Session, now: float) -> None:
        """A flight begins as the vehicle arms and ends as it disarms (a mission's ends with
        its result: `finish` then)."""
        armed = session.link.telemetry.armed
        if armed and self.armed_at is None:
            self.armed_at = now
            self._open(session)
        elif not armed and self.armed_at is not None:
            self.armed_at = None
            if self.ctx.mission_name is None:
                self.finish(session, self.pending)

    def _open(self, session: Session) -> None:
        with self.ctx.lock:
            if self.log_dir is None or self.log is not None:
                return
            fields = self.describe()
            try:
                self.log = FlightLog(self.log_dir, fields.get("mission") or "console")
            except OSError as exc:
                self.ctx.note(LogKind.INFO, f"cannot log this flight: {exc}", Severity.ERROR)
                return
            self.log.update(**fields)
            session.link.tlog = self.log.tlog
        self.ctx.note(LogKind.INFO, f"logging to {self.log.dir}")

    def finish(
        self, session: Session | None, result: FlightResult | None = None, closing: bool = False
    ) -> None:
        """Close the flight's log with `result` (a mission's) or the way it ended."""
        with self.ctx.lock:
            if self.log is None:
                return
            self.pending = None
            if session is not None:
                session.link.tlog = None
            armed = session is not None and session.link.telemetry.armed
            status = "disarmed"
            if closing:  # the console quit (asked first when armed)
                status = "console closed while armed" if armed else "console closed"
            stream = session.streamer.stats() if session else None
            self.log.close_with(result, status=status, stream=stream)
            self.log = None
