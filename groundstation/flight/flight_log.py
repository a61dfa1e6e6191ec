"""Flight logs: a directory per flight with the tlog of every message and a JSON summary.

    <log-dir>/<YYYYmmdd-HHMMSS>-<mission>/flight.tlog     pymavlink's format (mavlogdump.py,
                                                          MAVExplorer), both directions
    <log-dir>/<YYYYmmdd-HHMMSS>-<mission>/summary.json    mission, settings, vehicle
                                                          parameters, check results

The tlog is flushed at least every half second (`common.mavlink.tlog`), so a killed process
loses at most that; the summary is written when the flight starts ("status": "flying") and
replaced atomically when it ends, so it is never half written.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from common.mavlink.tlog import TlogWriter
from groundstation.flight.result import FlightResult
from groundstation.flight.streamer import StreamStats

__all__ = ["FlightLog"]

log = logging.getLogger(__name__)


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and infinities become null, numpy numbers plain numbers."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class FlightLog:
    """One flight's log directory."""

    def __init__(self, log_dir: str | Path, mission_name: str) -> None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", mission_name) or "flight"
        base = Path(log_dir) / f"{stamp}-{safe}"
        path, n = base, 1
        while path.exists():
            n += 1
            path = base.with_name(f"{base.name}-{n}")
        path.mkdir(parents=True)
        self.dir = path
        self.tlog = TlogWriter(path / "flight.tlog")
        self.summary_path = path / "summary.json"
        self.summary: dict[str, Any] = {"status": "flying", "started": time.time()}

    def update(self, **fields: Any) -> None:
        """Merge fields into the summary and write it (atomically). A disk that refuses it
        is warned about and the flight goes on; the next update tries again."""
        self.summary.update(fields)
        tmp = self.summary_path.with_suffix(".json.tmp")
        try:
            tmp.write_text(json.dumps(_clean(self.summary), indent=2), encoding="utf-8")
            os.replace(tmp, self.summary_path)
        except OSError as exc:
            log.warning("%s: cannot write the summary (%s)", self.summary_path, exc)

    def finish(self, **fields: Any) -> None:
        """Close the tlog and write the final summary, with how many records the tlog holds
        and how many it lost (a disk that stayed full)."""
        self.tlog.close()
        self.update(
            ended=time.time(), tlog_records=self.tlog.records, tlog_lost=self.tlog.lost, **fields
        )

    def close_with(
        self,
        result: FlightResult | None,
        *,
        status: str = "ended",
        stream: StreamStats | None = None,
        **fields: Any,
    ) -> None:
        """The summary of a flight that ended: its result (outcome, reason, every check, the
        stream's timing, the flight time), or without one (a console flight) `status` and
        `stream`; then close the tlog."""
        if result is not None:
            status, stream = result.outcome.value, result.stream
            fields.update(
                reason=result.reason,
                checks=[self.record(c) | {"passed": c.passed} for c in result.checks],
                flight_time=result.flight_time,
                path_start_unix=result.path_start_unix,
                home_enu=result.home_enu,
                mission_params=result.params_set,
                mission_params_not_restored=result.params_kept,
            )
            if result.experiment:
                fields.update(experiment=result.experiment)
        self.finish(status=status, stream=self.record(stream) if stream else None, **fields)

    @staticmethod
    def record(obj: Any) -> dict[str, Any]:
        """A dataclass as a JSON-ready dict."""
        return _clean(asdict(obj))
