"""`groundstation replay`'s comparison: a logged flight against its replay on the model.

Per segment of the flight (the mission's, or those the setpoints show: `segments`), within
the replayed stretch: the RMS and the maximum of the difference between the logged and the
replayed position (horizontal and 3D) and horizontal speed, at the log's own samples; the
speed loop identified on both (`flight_identification`, the same stretches); report's plots
with the two overlaid (`plots`); the table for the terminal and the JSON of `replay.json`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.analysis.flight_data import FlightData, LogError
from groundstation.analysis.flight_identification import IdentRow, identify_data
from groundstation.analysis.replay import Replay
from groundstation.analysis.segments import Segment, find_segments

__all__ = ["Comparison", "compare", "comparison_table", "write_comparison"]

FIGURES = ("rms_h", "max_h", "rms_3d", "max_3d", "rms_v", "max_v")
"""The differences per segment: position horizontal and 3D [m], horizontal speed [m/s]."""
FITTED = ("gain", "tau", "delay", "fit_percent")


@dataclass(frozen=True)
class Comparison:
    """What a replay says about a log."""

    replay: Replay
    segments_from: str
    segments: list[Segment]
    rows: list[dict[str, Any]]
    """Per segment, then the whole stretch ("all"): its name, start, end and FIGURES."""
    fits: list[dict[str, Any]]
    """Per stretch and axis fitted on both: the logged and the replayed speed loop."""
    fits_note: str


def _differences(data: FlightData, replayed: FlightData, a: float, b: float) -> dict[str, float]:
    t = data.pos.between(a, b).t
    dp = data.pos.at(t) - replayed.pos.at(t)
    dv = data.vel.at(t) - replayed.vel.at(t)
    ok = np.all(np.isfinite(dp), axis=1) & np.all(np.isfinite(dv), axis=1)
    if not np.any(ok):
        return dict.fromkeys(FIGURES, math.nan)
    h = np.linalg.norm(dp[ok, :2], axis=1)
    d3 = np.linalg.norm(dp[ok], axis=1)
    v = np.linalg.norm(dv[ok, :2], axis=1)
    out = {}
    for name, x in (("h", h), ("3d", d3), ("v", v)):
        out[f"rms_{name}"] = float(np.sqrt(np.mean(x**2)))
        out[f"max_{name}"] = float(np.max(x))
    return out


def _fit(rows: list[IdentRow]) -> dict[tuple[str, str], dict[str, float]]:
    return {
        (r.stretch, r.axis): {n: r.params[n] for n in FITTED[:3]} | {"fit_percent": r.fit_percent}
        for r in rows
    }


def _fits(r: Replay) -> tuple[list[dict[str, Any]], str]:
    """The speed loop fitted on the log and on the replay, stretch by stretch."""
    try:
        replayed = _fit(identify_data(r.replayed, "speed"))
        logged = _fit(identify_data(r.logged, "speed"))
    except LogError as exc:
        return [], str(exc).split(": ", 1)[-1]
    both = [k for k in logged if k in replayed]
    fits = [
        {"stretch": s, "axis": a, "logged": logged[s, a], "replayed": replayed[s, a]}
        for s, a in both
    ]
    return fits, "" if fits else "no stretch fitted on both"


def compare(r: Replay) -> Comparison:
    """The differences and the fits of a replay."""
    segments, how, _ = find_segments(r.logged)
    inside = [s for s in segments if s.end > r.start and s.start < r.end]
    rows = []
    for seg in inside:
        a, b = max(seg.start, r.start), min(seg.end, r.end)
        rows.append(
            {"segment": seg.name, "start": a, "end": b} | _differences(r.logged, r.replayed, a, b)
        )
    whole = _differences(r.logged, r.replayed, r.start, r.end)
    rows.append({"segment": "all", "start": r.start, "end": r.end} | whole)
    fits, note = _fits(r)
    return Comparison(r, how, inside, rows, fits, note)


def _cell(v: float, digits: int = 3) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def comparison_table(c: Comparison) -> str:
    """The comparison as plain text for the terminal."""
    r = c.replay
    d = r.logged
    out = [
        f"{d.path}: replayed {r.start:.1f}-{r.end:.1f} s (its longest OFFBOARD stretch) on the "
        f"{r.model} model, seed {r.seed}; {r.settings}; segments {c.segments_from}",
    ]
    if d.truncated:
        out.append(f"note: the log is cut short at {d.end:.1f} s: replayed up to there")
    head = [
        "segment",
        "t [s]",
        "dur [s]",
        "rms dh [m]",
        "max dh [m]",
        "rms d3D [m]",
        "max d3D [m]",
        "rms dv [m/s]",
        "max dv [m/s]",
    ]
    cells = [
        [
            row["segment"],
            f"{row['start']:.1f}",
            f"{row['end'] - row['start']:.1f}",
            *(_cell(row[f]) for f in FIGURES),
        ]
        for row in c.rows
    ]
    widths = [max(len(h), *(len(x[i]) for x in cells)) for i, h in enumerate(head)]
    out.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    out += [
        "  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip() for row in cells
    ]
    out.append("(logged minus replayed: position horizontal and 3D, horizontal speed)")
    if not c.fits:
        out.append(f"speed loop: not identified ({c.fits_note})")
    for f in c.fits:
        said = []
        for side in ("logged", "replayed"):
            p = f[side]
            said.append(
                f"{side} K {p['gain']:.3g}, tau {p['tau']:.3g} s, L {p['delay']:.3g} s "
                f"(fit {p['fit_percent']:.0f} %)"
            )
        out.append(f"speed loop, {f['stretch']} {f['axis']}: " + "; ".join(said))
    return "\n".join(out) + "\n"


def as_json(c: Comparison) -> dict[str, Any]:
    """`replay.json`: the replay's settings, differences and fits (NaN as null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return None if isinstance(v, float) and not math.isfinite(v) else v

    r = c.replay
    return clean(
        {
            "log": str(r.logged.path),
            "truncated": r.logged.truncated,
            "start": r.start,
            "end": r.end,
            "model": r.model,
            "seed": r.seed,
            "settings": r.settings,
            "segments_from": c.segments_from,
            "differences": c.rows,
            "speed_loop": c.fits,
            "speed_loop_note": c.fits_note,
        }
    )


def write_comparison(c: Comparison, out: Path) -> list[Path]:
    """Report's plots, the log and the replay overlaid, and replay.json into `out`;
    returns the files (OSError as the disk says)."""
    from groundstation.analysis.plots import Flown, plot_all  # noqa: PLC0415 - matplotlib

    out.mkdir(parents=True, exist_ok=True)
    r = c.replay
    flights = [
        Flown(r.logged, "logged", c.segments),
        Flown(r.replayed, f"replayed ({r.model} model, seed {r.seed})", c.segments),
    ]
    images = plot_all(flights, out)
    path = out / "replay.json"
    path.write_text(json.dumps(as_json(c), indent=2) + "\n", encoding="utf-8")
    return [*images, path]
