"""The paper's figures from flight logs, as PNG files (matplotlib, headless).

One figure per view, each with units, a legend and the segment boundaries marked: altitude
command and response (Fig. 6), position per axis (Fig. 7), speed (Fig. 8), attitude (Fig. 9),
the x-y track against the reference on equal axes (Figs. 10, 11), and the tracking error
against time. Two or more logs overlay, each in its colour (the reference drawn once, from
the first), as the full and the reduced model do in Fig. 5.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only, no display needed

import matplotlib.pyplot as plt
import numpy as np

from groundstation.analysis.flight_data import FlightData, Series
from groundstation.analysis.segments import Segment

__all__ = ["Flown", "plot_all"]

MARGIN = 3.0
"""Seconds shown before the first segment and after the last."""


@dataclass(frozen=True)
class Flown:
    """A log to draw, with its label and segments."""

    data: FlightData
    label: str
    segments: list[Segment]

    @property
    def window(self) -> tuple[float, float]:
        """The time span drawn: the segments with a margin (the whole log without any)."""
        if not self.segments:
            return 0.0, self.data.end
        return self.segments[0].start - MARGIN, self.segments[-1].end + MARGIN


MAX_POINTS = 4000
"""Points drawn per line at most (a 10-minute log has 30,000; the eye sees no difference)."""


def _cut(s: Series, flown: Flown) -> Series:
    """The samples in the window drawn, thinned to `MAX_POINTS`."""
    inside = s.between(*flown.window)
    step = max(1, len(inside) // MAX_POINTS)
    return Series(inside.t[::step], inside.v[::step])


def _boundaries(ax: plt.Axes, flown: Flown, names: bool = True) -> None:
    """The segments' boundaries as dashed lines, their names on the top axes only."""
    for seg in flown.segments:
        ax.axvline(seg.start, color="0.7", lw=0.8, ls="--", zorder=0)
        if names:
            ax.text(
                seg.start, 1.0, f" {seg.name}", transform=ax.get_xaxis_transform(),
                fontsize=7, va="top", color="0.4", rotation=90,
            )  # fmt: skip
    if flown.segments:
        ax.axvline(flown.segments[-1].end, color="0.7", lw=0.8, ls="--", zorder=0)


def _time_plot(
    flights: list[Flown],
    rows: list[tuple[str, str, int, float]],
    response: str,
    reference: str | None,
    title: str,
) -> plt.Figure:
    """Stacked axes of a quantity's components against time; `rows`: (label, unit, column,
    scale)."""
    fig, axes = plt.subplots(len(rows), 1, sharex=True, figsize=(9, 2.4 * len(rows) + 0.6))
    axes = np.atleast_1d(axes)
    for k, (ax, (label, unit, col, scale)) in enumerate(zip(axes, rows, strict=True)):
        if reference is not None:
            ref = _cut(getattr(flights[0].data, reference), flights[0])
            ax.plot(ref.t, ref.v[:, col] * scale, "k--", lw=1.0, label="reference")
        for i, f in enumerate(flights):
            resp = _cut(getattr(f.data, response), f)
            ax.plot(resp.t, resp.v[:, col] * scale, color=f"C{i}", lw=1.2, label=f.label)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        _boundaries(ax, flights[0], names=k == 0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.93, bottom=0.07, hspace=0.15)
    return fig


def _track(flights: list[Flown]) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 7))
    ref = _cut(flights[0].data.ref_pos, flights[0])
    ax.plot(ref.v[:, 0], ref.v[:, 1], "k--", lw=1.0, label="reference")
    for i, f in enumerate(flights):
        pos = _cut(f.data.pos, f)
        ax.plot(pos.v[:, 0], pos.v[:, 1], color=f"C{i}", lw=1.2, label=f.label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("x-y track against the reference (Figs. 10, 11)")
    return fig


def _errors(flights: list[Flown]) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for i, f in enumerate(flights):
        pos = _cut(f.data.pos, f)
        ref = f.data.ref_pos.at(pos.t)
        err_h = np.linalg.norm(pos.v[:, :2] - ref[:, :2], axis=1)
        err_3d = np.linalg.norm(pos.v - ref, axis=1)
        ax.plot(pos.t, err_h, color=f"C{i}", lw=1.2, label=f"{f.label}: horizontal")
        ax.plot(pos.t, err_3d, color=f"C{i}", lw=0.8, ls=":", label=f"{f.label}: 3D")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _boundaries(ax, flights[0])
    ax.set_title("tracking error against time")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.9, bottom=0.15)
    return fig


def plot_all(flights: list[Flown], out: Path) -> list[Path]:
    """Every figure into `out` (PNG); returns the files written."""
    deg = 180.0 / np.pi
    views = {
        "altitude": lambda: _time_plot(
            flights, [("z", "m", 2, 1.0)], "pos", "ref_pos", "Altitude (Fig. 6)"
        ),
        "position": lambda: _time_plot(
            flights,
            [("x (east)", "m", 0, 1.0), ("y (north)", "m", 1, 1.0), ("z (up)", "m", 2, 1.0)],
            "pos",
            "ref_pos",
            "Position per axis (Fig. 7)",
        ),
        "speed": lambda: _time_plot(
            flights,
            [("vx", "m/s", 0, 1.0), ("vy", "m/s", 1, 1.0), ("vz", "m/s", 2, 1.0)],
            "vel",
            "ref_vel",
            "Speed (Fig. 8)",
        ),
        "attitude": lambda: _time_plot(
            flights,
            [("roll", "deg", 0, deg), ("pitch", "deg", 1, deg), ("yaw", "deg", 2, deg)],
            "att",
            None,
            "Attitude (Fig. 9)",
        ),
        "track": lambda: _track(flights),
        "error": lambda: _errors(flights),
    }
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, draw in views.items():
        if name == "attitude" and not any(len(f.data.att) for f in flights):
            continue
        fig = draw()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
