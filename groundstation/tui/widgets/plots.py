"""Live plots: the x-y track against the reference path, height against time, and the
tracking error against time (textual-plotext). They redraw from the operator's bounded
track at the screen's refresh (10 Hz), decimated so a long flight costs the same."""

from __future__ import annotations

import math

import numpy as np
from textual_plotext import PlotextPlot

from groundstation.operator import OperatorState

POINTS = 300
"""At most this many points per line."""
MIN_SPAN = 4.0
"""[m] The x-y plot shows at least this much."""


def _decimate(rows: list | np.ndarray) -> list | np.ndarray:
    step = max(1, len(rows) // POINTS)
    return rows[::step]


def _span(values: list[float], least: float) -> tuple[float, float]:
    """Axis limits covering `values`, at least `least` wide (centimetres of GPS noise must
    not look like metres of motion)."""
    lo, hi = (min(values), max(values)) if values else (0.0, 0.0)
    pad = max(0.0, least - (hi - lo)) / 2
    return lo - pad, hi + pad


class _Plot(PlotextPlot):
    title = ""

    def on_mount(self) -> None:
        super().on_mount()
        self.plt.title(self.title)

    def _start(self) -> object:
        plt = self.plt
        plt.clear_data()
        plt.title(self.title)
        return plt


class TrackPlot(_Plot):
    """x-y (east-north, from home) of the vehicle and of the reference, with the path of
    the trajectory being flown, or a preview path when one is set."""

    title = "track x-y [m]"
    preview: np.ndarray | None = None

    def show(self, st: OperatorState) -> None:
        """Draw the track."""
        plt = self._start()
        home = st.home
        path = self.preview if self.preview is not None else (
            st.planned - home if st.planned is not None else None)
        if path is not None and len(path):
            path = _decimate(path)
            plt.plot(path[:, 0].tolist(), path[:, 1].tolist(),
                     label="preview" if self.preview is not None else "path", marker="dot",
                     color="gray")
        rows = _decimate(st.track)
        xs, ys = [], []
        if path is not None and len(path):
            xs, ys = path[:, 0].tolist(), path[:, 1].tolist()
        refs = [r[2] - home for r in rows if r[2] is not None]
        if refs:
            plt.plot([p[0] for p in refs], [p[1] for p in refs], label="reference",
                     marker="braille")
        if rows:
            vx, vy = [r[1][0] - home[0] for r in rows], [r[1][1] - home[1] for r in rows]
            plt.plot(vx, vy, label="vehicle", marker="braille")
            xs, ys = xs + vx, ys + vy
        plt.xlim(*_span(xs, MIN_SPAN))
        plt.ylim(*_span(ys, MIN_SPAN))
        self.refresh()


class HeightPlot(_Plot):
    """Height above home against time."""

    title = "height [m] / time [s]"

    def show(self, st: OperatorState) -> None:
        """Draw the height."""
        plt = self._start()
        rows = _decimate(st.track)
        h0 = st.home[2]
        if rows:
            ref = [(r[0], r[2][2] - h0) for r in rows if r[2] is not None]
            if ref:
                plt.plot([a for a, _ in ref], [b for _, b in ref], label="reference",
                         marker="braille")
            heights = [r[1][2] - h0 for r in rows]
            plt.plot([r[0] for r in rows], heights, label="vehicle", marker="braille")
            plt.ylim(*_span(heights + [b for _, b in ref], MIN_SPAN / 2))
        self.refresh()


class ErrorPlot(_Plot):
    """Horizontal distance from the reference against time."""

    title = "tracking error [m] / time [s]"

    def show(self, st: OperatorState) -> None:
        """Draw the error."""
        plt = self._start()
        rows = [r for r in _decimate(st.track) if r[2] is not None]
        if rows:
            plt.plot([r[0] for r in rows],
                     [math.hypot(r[1][0] - r[2][0], r[1][1] - r[2][1]) for r in rows],
                     marker="braille")
        self.refresh()
