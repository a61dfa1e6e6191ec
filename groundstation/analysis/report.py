"""`groundstation report`: one or more flight logs judged as the paper judges its flights.

For each log: its segments (`segments`), each segment's figures (`metrics`; the true
position's tracking error beside the estimate's where the log has the simulator's truth)
and what they hide in words (a lead, a level leg off its height), the mission's checks (as
the flight judged them, from its summary.json; evaluated again on the log for a mission
given with `--mission`), and where the log ends if it was cut short. Then the plots
(`plots`, the logs overlaid, each under its label), a Markdown report embedding them with
the tables, the same tables in the terminal, and `as_json` for scripts. Nothing is written
next to the logs but the report's own directory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.analysis.flight_data import FlightData, load_flight
from groundstation.analysis.metrics import (
    SegmentMetrics,
    delay_text,
    mission_checks,
    notes,
    segment_metrics,
)
from groundstation.analysis.plots import Flown, plot_all
from groundstation.analysis.segments import find_segments, mission_of
from groundstation.mission.checks import CheckResult

__all__ = ["LogReport", "analyse", "as_json", "markdown", "table"]

COLUMNS = (
    ("segment", "name", "{}"),
    ("kind", "kind", "{}"),
    ("t [s]", "start", "{:.1f}"),
    ("dur [s]", "duration", "{:.1f}"),
    ("rms h [m]", "rms_h", "{:.3f}"),
    ("max h [m]", "max_h", "{:.3f}"),
    ("rms 3D [m]", "rms_3d", "{:.3f}"),
    ("max 3D [m]", "max_3d", "{:.3f}"),
    ("max dz [m]", "max_v", "{:.3f}"),
    ("steady [m]", "steady_error", "{:.3f}"),
    ("overshoot [%]", "overshoot", "{:.1f}"),
    ("delay [s]", "delay", "{:.3f}"),
    ("rms dv [m/s]", "rms_speed", "{:.2f}"),
    ("max dv [m/s]", "max_speed", "{:.2f}"),
    ("v delay [s]", "speed_delay", "{:.3f}"),
)
"""The table's columns: header, metric, format (delays to the millisecond, as the checks)."""
TRUTH_COLUMNS = (
    ("true rms h [m]", "true_rms_h", "{:.3f}"),
    ("true max h [m]", "true_max_h", "{:.3f}"),
    ("true rms 3D [m]", "true_rms_3d", "{:.3f}"),
    ("true max 3D [m]", "true_max_3d", "{:.3f}"),
)
"""The true position's tracking error, beside the estimate's where the log has the truth."""


@dataclass
class LogReport:
    """What one log says."""

    data: FlightData
    segments_from: str
    metrics: list[SegmentMetrics]
    checks: list[CheckResult] = field(default_factory=list)
    flown: Flown | None = None
    checks_from: str = ""
    """Where the checks come from: the flight's summary or the log evaluated again."""

    @property
    def has_truth(self) -> bool:
        """The log has the simulator's true position (HIL_STATE_QUATERNION)."""
        return len(self.data.true_pos) >= 2

    @property
    def columns(self) -> tuple[tuple[str, str, str], ...]:
        """The table's columns for this log: the truth's only where it has one."""
        return COLUMNS + TRUTH_COLUMNS if self.has_truth else COLUMNS

    @property
    def truth_line(self) -> str:
        """The truth against the estimate, in one line ("" without the truth)."""
        if not self.has_truth:
            return ""
        pairs = [(m.max_3d, m.true_max_3d) for m in self.metrics]
        pairs = [(e, t) for e, t in pairs if math.isfinite(e) and math.isfinite(t)]
        if not pairs:
            return ""
        est, true = max(p[0] for p in pairs), max(p[1] for p in pairs)
        return (
            f"truth: the simulator's true position (HIL_STATE_QUATERNION) against the same "
            f"reference, largest 3D error {true:.3f} m (the estimate's {est:.3f} m); the "
            f"checks judge the estimate"
        )

    @property
    def notes(self) -> list[str]:
        """What the numbers hide, in words."""
        return [n for m in self.metrics for n in notes(m)]

    @property
    def ending(self) -> str:
        """Where the log ends, and whether it was cut short."""
        d = self.data
        text = f"{d.end:.1f} s of log"
        if d.truncated:
            text += f", cut short at {d.end:.1f} s (the writer stopped mid-record)"
        if d.damaged:
            text += f", {d.damaged} damaged bytes or packets skipped"
        if self.metrics and len(d.pos) and self.metrics[-1].end > d.pos.t[-1] + 0.5:
            text += f"; the log ends inside segment '{self.metrics[-1].name}'"
        return text


def _flown_checks(data: FlightData) -> list[CheckResult]:
    """The checks as the flight judged them, from the summary.json beside the log (none if
    it has none): the numbers `fly` printed."""
    found = mission_of(data, None)
    rows = found[1].get("checks") if isinstance(found, tuple) else None
    out = []
    for c in rows if isinstance(rows, list) else []:
        try:
            value = math.nan if c["value"] is None else float(c["value"])
            out.append(CheckResult(c["segment"], c["check"], float(c["limit"]), value, c["unit"]))
        except (KeyError, TypeError, ValueError):
            return []  # not one of ours: evaluated again instead
    return out


def analyse(
    paths: list[Path], mission: Path | None = None, labels: list[str] | None = None
) -> list[LogReport]:
    """Read and judge each log (`LogError`, one line, for a log that cannot be); `labels`
    name the logs in the plots (default: their flight's directory, or their file)."""
    reports = []
    for i, path in enumerate(paths):
        data = load_flight(path)
        data.require("pos")
        segments, how, placed = find_segments(data, mission)
        metrics = [segment_metrics(data, s) for s in segments]
        checks, checks_from = (_flown_checks(data), "the flight (summary.json)")
        if placed is not None and (mission is not None or not checks):
            checks, checks_from = mission_checks(data, *placed), "the log, evaluated again"
        label = (
            labels[i] if labels else path.parent.name if path.name == "flight.tlog" else path.stem
        )
        flown = Flown(data, label or f"log {i + 1}", segments)
        reports.append(LogReport(data, how, metrics, checks, flown, checks_from if checks else ""))
    return reports


def _cell(value: Any, fmt: str) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    return fmt.format(value)


def _rows(r: LogReport) -> list[list[str]]:
    rows = []
    for m in r.metrics:
        values = m.row() | {"duration": m.end - m.start}
        rows.append([_cell(values[key], fmt) for _, key, fmt in r.columns])
    return rows


def _measured(c: CheckResult) -> str:
    """A check's measured value, a delay in words (a negative one is a lead)."""
    if not math.isfinite(c.value):
        return "n/a"
    return delay_text(c.value) if c.check == "delay" else f"{c.value:.3f} {c.unit}"


def _check_text(c: CheckResult) -> str:
    return f"{_measured(c)} (limit {c.limit:g} {c.unit}) {'pass' if c.passed else 'FAIL'}"


def table(reports: list[LogReport]) -> str:
    """The metrics and checks of every log, as plain text for the terminal."""
    out = []
    for r in reports:
        out.append(f"{r.data.path}: {r.ending}; segments {r.segments_from}")
        header = [c[0] for c in r.columns]
        rows = _rows(r)
        widths = [max([len(h), *(len(row[i]) for row in rows)]) for i, h in enumerate(header)]
        out.append("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
        out.extend("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows)
        if r.truth_line:
            out.append(r.truth_line)
        if r.checks:
            out.append(f"checks, from {r.checks_from}:")
        out.extend(f"check {c.segment} {c.check}: {_check_text(c)}" for c in r.checks)
        out.extend(f"note: {n}" for n in r.notes)
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def markdown(reports: list[LogReport], images: list[Path], out: Path) -> str:
    """The report as Markdown, the plots embedded by their paths relative to `out`."""
    lines = ["# Flight report", ""]
    for r in reports:
        lines += [f"## `{r.data.path}`", "", f"- {r.ending}", f"- segments {r.segments_from}"]
        if r.data.reference_source:
            lines.append(f"- reference: {r.data.reference_source}")
        lines += ["", "| " + " | ".join(c[0] for c in r.columns) + " |"]
        lines.append("|" + "---|" * len(r.columns))
        lines += ["| " + " | ".join(row) + " |" for row in _rows(r)]
        if r.truth_line:
            lines += ["", r.truth_line[0].upper() + r.truth_line[1:] + "."]
        if r.checks:
            lines += [
                "",
                f"Checks, from {r.checks_from}:",
                "",
                "| check | segment | measured | limit | verdict |",
                "|---|---|---|---|---|",
            ]
            lines += [
                f"| {c.check} | {c.segment} | {_measured(c)} | {c.limit:g} {c.unit} "
                f"| {'pass' if c.passed else '**FAIL**'} |"
                for c in r.checks
            ]
        if r.notes:
            lines += ["", *(f"- {n}" for n in r.notes)]
        lines.append("")
    for image in images:
        lines += [f"![{image.stem}]({image.relative_to(out)})", ""]
    return "\n".join(lines)


def as_json(reports: list[LogReport]) -> list[dict[str, Any]]:
    """The same, for scripts (NaN as null)."""

    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return [
        {
            "log": str(r.data.path),
            "end": r.data.end,
            "truncated": r.data.truncated,
            "segments_from": r.segments_from,
            "segments": [{k: clean(v) for k, v in m.row(r.has_truth).items()} for m in r.metrics],
            "notes": r.notes,
            "checks_from": r.checks_from,
            "checks": [
                {
                    "segment": c.segment,
                    "check": c.check,
                    "value": clean(c.value),
                    "limit": c.limit,
                    "unit": c.unit,
                    "passed": c.passed,
                }
                for c in r.checks
            ],
        }
        for r in reports
    ]


def write_report(reports: list[LogReport], out: Path, figure_numbers: bool = False) -> Path:
    """Plots (PNG and PDF; `figure_numbers`: the paper's in their titles) and report.md into
    `out`; returns the Markdown file."""
    flown = [r.flown for r in reports if r.flown is not None]
    images = plot_all(flown, out, figure_numbers) if flown else []
    path = out / "report.md"
    path.write_text(markdown(reports, images, out), encoding="utf-8")
    return path
