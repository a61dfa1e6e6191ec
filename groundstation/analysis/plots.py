"""The paper's figures from flight logs, as PNG and PDF files (matplotlib, headless).

One figure per view, every axis labelled with its unit, a legend, and the segments'
boundaries marked with their names above the plot: altitude command and response (Fig. 6),
position per axis (Fig. 7), speed (Fig. 8), attitude and its command where the log has
ATTITUDE_TARGET (Fig. 9), the x-y track against the reference on equal axes (Figs. 10, 11),
and the tracking error against time; where a log has the simulator's true position, the
position views draw it too (dash-dot, in the log's colour: "(truth)"). Two or more logs
overlay, each in its colour (the reference drawn once, from the first), as the full and the
reduced model do in Fig. 5.
Titles name the paper's figure only when asked (`figure_numbers`). And for `identify`: each
fit's measured output against its model's, with the residuals' autocorrelation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
    """The segments' boundaries as dashed lines; their names (`names`) as the ticks of an
    axis above the plot, where they cover no curve and the layout keeps them whole."""
    edges = [seg.start for seg in flown.segments]
    for x in [*edges, *([flown.segments[-1].end] if flown.segments else [])]:
        ax.axvline(x, color="0.7", lw=0.8, ls="--", zorder=0)
    if names and edges:
        top = ax.secondary_xaxis("top")
        top.set_xticks(edges, [seg.name for seg in flown.segments], rotation=90, fontsize=7)
        top.tick_params(length=0, colors="0.35")


TRUTH_STYLE: dict[str, Any] = {"lw": 0.9, "ls": "-.", "alpha": 0.8}
"""How a log's true position is drawn beside its estimate (labelled `label (truth)`)."""


def _truth_label(f: Flown) -> str:
    return f"{f.label} (truth)"


def _time_plot(
    flights: list[Flown],
    rows: list[tuple[str, str, int, float]],
    response: str,
    reference: str | None,
    title: str,
    ref_label: str = "reference",
    truth: str | None = None,
) -> plt.Figure:
    """Stacked axes of a quantity's components against time; `rows`: (label, unit, column,
    scale); `reference` drawn where the first log has it, `truth` where each has it."""
    fig, axes = plt.subplots(
        len(rows), 1, sharex=True, figsize=(9, 2.4 * len(rows) + 1.4), layout="constrained"
    )
    axes = np.atleast_1d(axes)
    ref = _cut(getattr(flights[0].data, reference), flights[0]) if reference else None
    for k, (ax, (label, unit, col, scale)) in enumerate(zip(axes, rows, strict=True)):
        if ref is not None and len(ref):
            ax.plot(ref.t, ref.v[:, col] * scale, "k--", lw=1.0, label=ref_label)
        for i, f in enumerate(flights):
            resp = _cut(getattr(f.data, response), f)
            ax.plot(resp.t, resp.v[:, col] * scale, color=f"C{i}", lw=1.2, label=f.label)
            true = _cut(getattr(f.data, truth), f) if truth else None
            if true is not None and len(true):
                ax.plot(
                    true.t,
                    true.v[:, col] * scale,
                    color=f"C{i}",
                    label=_truth_label(f),
                    **TRUTH_STYLE,
                )
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(alpha=0.3)
        _boundaries(ax, flights[0], names=k == 0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def _track(flights: list[Flown], title: str) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    ref = _cut(flights[0].data.ref_pos, flights[0])
    ax.plot(ref.v[:, 0], ref.v[:, 1], "k--", lw=1.0, label="reference")
    for i, f in enumerate(flights):
        pos = _cut(f.data.pos, f)
        ax.plot(pos.v[:, 0], pos.v[:, 1], color=f"C{i}", lw=1.2, label=f.label)
        true = _cut(f.data.true_pos, f)
        if len(true):
            ax.plot(true.v[:, 0], true.v[:, 1], color=f"C{i}", label=_truth_label(f), **TRUTH_STYLE)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def _errors(flights: list[Flown], title: str) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(9, 4.0), layout="constrained")
    for i, f in enumerate(flights):
        pos = _cut(f.data.pos, f)
        ref = f.data.ref_pos.at(pos.t)
        err_h = np.linalg.norm(pos.v[:, :2] - ref[:, :2], axis=1)
        err_3d = np.linalg.norm(pos.v - ref, axis=1)
        ax.plot(pos.t, err_h, color=f"C{i}", lw=1.2, label=f"{f.label}: horizontal")
        ax.plot(pos.t, err_3d, color=f"C{i}", lw=0.8, ls=":", label=f"{f.label}: 3D")
        true = _cut(f.data.true_pos, f)
        if len(true):
            ref = f.data.ref_pos.at(true.t)
            err = np.linalg.norm(true.v[:, :2] - ref[:, :2], axis=1)
            ax.plot(
                true.t, err, color=f"C{i}", label=f"{_truth_label(f)}: horizontal", **TRUTH_STYLE
            )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _boundaries(ax, flights[0])
    fig.suptitle(title)
    return fig


FORMATS = ("png", "pdf")
"""Each figure as a picture and as vectors (for a paper)."""


def save(fig: plt.Figure, out: Path, name: str) -> Path:
    """The figure in every format of `FORMATS` into `out`; returns the PNG."""
    out.mkdir(parents=True, exist_ok=True)
    for ext in FORMATS:
        fig.savefig(out / f"{name}.{ext}", dpi=110)
    plt.close(fig)
    return out / f"{name}.{FORMATS[0]}"


TITLES = {
    "altitude": ("Altitude", "Fig. 6"),
    "position": ("Position per axis", "Fig. 7"),
    "speed": ("Speed", "Fig. 8"),
    "attitude": ("Attitude", "Fig. 9"),
    "track": ("x-y track against the reference", "Figs. 10, 11"),
    "error": ("Tracking error against time", ""),
}
"""Each view's title, and the paper's figure it matches."""


def plot_all(flights: list[Flown], out: Path, figure_numbers: bool = False) -> list[Path]:
    """Every figure into `out` (PNG and PDF; `figure_numbers`: the paper's in the titles);
    returns the PNG files written."""
    deg = 180.0 / np.pi
    title = {
        k: f"{name} ({fig})" if figure_numbers and fig else name
        for k, (name, fig) in TITLES.items()
    }
    command = "att_sp" if any(len(f.data.att_sp) for f in flights[:1]) else None
    views = {
        "altitude": lambda: _time_plot(
            flights,
            [("z (up)", "m", 2, 1.0)],
            "pos",
            "ref_pos",
            title["altitude"],
            truth="true_pos",
        ),
        "position": lambda: _time_plot(
            flights,
            [("x (east)", "m", 0, 1.0), ("y (north)", "m", 1, 1.0), ("z (up)", "m", 2, 1.0)],
            "pos",
            "ref_pos",
            title["position"],
            truth="true_pos",
        ),
        "speed": lambda: _time_plot(
            flights,
            [
                ("vx (east)", "m/s", 0, 1.0),
                ("vy (north)", "m/s", 1, 1.0),
                ("vz (up)", "m/s", 2, 1.0),
            ],
            "vel",
            "ref_vel",
            title["speed"],
        ),
        "attitude": lambda: _time_plot(
            flights,
            [("roll", "deg", 0, deg), ("pitch", "deg", 1, deg), ("yaw", "deg", 2, deg)],
            "att",
            command,
            title["attitude"] + ("" if command else " (no command in the log)"),
            "command",
        ),
        "track": lambda: _track(flights, title["track"]),
        "error": lambda: _errors(flights, title["error"]),
    }
    written = []
    for name, draw in views.items():
        if name == "attitude" and not any(len(f.data.att) for f in flights):
            continue
        written.append(save(draw(), out, name))
    return written


def plot_fit(
    name: str,
    t: np.ndarray,
    measured: np.ndarray,
    model: np.ndarray,
    label: str,
    title: str,
    out: Path,
) -> Path:
    """A fit's measured output against its model's over time, and below it the residuals'
    autocorrelation with the band that white residuals stay inside 95 % of the time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), layout="constrained")
    top.plot(t, measured, color="C0", lw=1.2, label="measured")
    top.plot(t, model, color="C1", lw=1.2, ls="--", label="model")
    top.set_xlabel("time [s]")
    top.set_ylabel(label)
    top.grid(alpha=0.3)
    top.legend(fontsize=8)
    res = measured - model
    res = res - res.mean()
    lags = min(50, len(res) - 1)
    acf = np.array([1.0] + [float(res[:-k] @ res[k:]) for k in range(1, lags + 1)])
    acf[1:] /= max(float(res @ res), 1e-300)
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    bottom.bar(np.arange(lags + 1) * dt, acf, width=0.8 * dt, color="C0")
    band = 1.96 / np.sqrt(len(res))
    bottom.axhspan(-band, band, color="0.85", zorder=0, label="white: 95 % inside")
    bottom.set_xlabel("lag [s]")
    bottom.set_ylabel("residual autocorrelation [-]")
    bottom.grid(alpha=0.3)
    bottom.legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, out, name)
