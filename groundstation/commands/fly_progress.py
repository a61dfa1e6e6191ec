"""Terminal output of a scripted flight: a live progress line and the summary table.

On a terminal the progress is one line redrawn in place (phase, segment, time, tracking
error); otherwise (a log file, CI) it is a plain line per phase and every `PLAIN_EVERY`
seconds of mission time. The summary lists every check with its limit, what was measured
and the verdict.
"""

from __future__ import annotations

import math
import sys
from typing import TextIO

from groundstation.flight.result import FlightResult
from groundstation.mission.runner import Phase

__all__ = ["ProgressPrinter", "summary_table"]

PLAIN_EVERY = 10.0
"""[s of mission time] between two plain progress lines."""


class ProgressPrinter:
    """Receives the runner's progress calls and prints them."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self._phase: Phase | None = None
        self._next_plain = 0.0

    def __call__(self, phase: Phase, segment: str, t: float, total: float, error: float) -> None:
        if phase != self._phase:
            self._phase = phase
            self._line(f"{phase.value}", final=True)
            self._next_plain = 0.0
        if phase != Phase.FLYING or t < 0:
            return
        err = f"{error:5.2f} m" if math.isfinite(error) else "  -  "
        text = f"flying  {segment:<16.16} {max(t, 0):6.1f} / {total:.1f} s  error {err}"
        if self.tty:
            bar = int(20 * min(max(t / total, 0), 1)) if total > 0 else 0
            self._line(f"[{'#' * bar}{'.' * (20 - bar)}] {text}", final=False)
        elif t >= self._next_plain:
            self._next_plain = t + PLAIN_EVERY
            self._line(text, final=True)

    def _line(self, text: str, final: bool) -> None:
        if self.tty:
            self.stream.write("\r\x1b[2K" + text + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End a redrawn line."""
        if self.tty:
            self.stream.write("\n")


def summary_table(result: FlightResult) -> str:
    """The flight's outcome and every check, as text."""
    lines = [f"outcome: {result.outcome.value}" + (f" ({result.reason})" if result.reason else "")]
    if result.stream is not None:
        s = result.stream
        lines.append(
            f"setpoints: {s.sent} sent, {s.late} late, {s.skipped} skipped, "
            f"lateness p99 {s.lateness_p99 * 1e3:.2f} ms"
        )
    if result.checks:
        w = max(len("segment"), *(len(c.segment) for c in result.checks))
        lines.append(f"{'segment':<{w}}  {'check':<15} {'limit':>9} {'measured':>9}  verdict")
        for c in result.checks:
            value = f"{c.value:9.3f}" if math.isfinite(c.value) else "      n/a"
            lines.append(
                f"{c.segment:<{w}}  {c.check:<15} {c.limit:8.3g}{c.unit:<1} "
                f"{value}{c.unit:<1}  {'pass' if c.passed else 'FAIL'}"
            )
        failed = sum(not c.passed for c in result.checks)
        lines.append(f"{len(result.checks) - failed} of {len(result.checks)} checks passed")
    elif result.outcome.value == "completed":
        lines.append("no checks in this mission")
    if result.params_set:
        kept = set(result.params_kept)
        said = [
            f"{n} {v:g}" + (" (NOT restored)" if n in kept else "")
            for n, v in result.params_set.items()
        ]
        lines.append("parameters for this flight: " + ", ".join(said))
    others = [n for n in result.params_kept if n not in result.params_set]
    if others:
        lines.append("parameters NOT restored: " + ", ".join(others))
    return "\n".join(lines)
