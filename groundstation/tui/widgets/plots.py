"""Live plots: the x-y track against the reference path, height against time, and the
tracking error against time (textual-plotext). They redraw from the screen's copy of the
operator's bounded track (`groundstation.console.track`) at the screen's refresh (10 Hz), decimated
so a long flight costs the same."""

from __future__ import annotations

from typing import Any

import numpy as np
from textual_plotext import PlotextPlot

from groundstation.console.api import OperatorState

POINTS = 300
"""At most this many points per line."""
MIN_SPAN = 4.0
"""[m] The x-y plot shows at least this much."""


def _decimate(rows: np.ndarray) -> np.ndarray:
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

    def show(self, st: OperatorState, track: np.ndarray) -> None:
        """Draw a state and the screen's copy of the track."""
        raise NotImplementedError

    def _start(self) -> Any:
        plt = self.plt
        plt.clear_data()
        plt.title(self.title)
        return plt


class TrackPlot(_Plot):
    """x-y (east-north, from home) of the vehicle and of the reference, with the path of
    the trajectory being flown, or a preview path when one is set."""

    title = "track x-y [m]"
    preview: np.ndarray | None = None

    def show(self, st: OperatorState, track: np.ndarray) -> None:
        """Draw the track (rows of `groundstation.console.track`)."""
        plt = self._start()
        home = st.home
        path = (
            self.preview
            if self.preview is not None
            else (st.planned - home if st.planned is not None else None)
        )
        xs, ys = [], []
        if path is not None and len(path):
            path = _decimate(path)
            xs, ys = path[:, 0].tolist(), path[:, 1].tolist()
            plt.plot(
                xs,
                ys,
                label="preview" if self.preview is not None else "path",
                marker="dot",
                color="gray",
            )
        rows = _decimate(track)
        refs = rows[~np.isnan(rows[:, 4])]
        if len(refs):
            plt.plot(
                (refs[:, 4] - home[0]).tolist(),
                (refs[:, 5] - home[1]).tolist(),
                label="reference",
                marker="braille",
            )
        if len(rows):
            vx, vy = (rows[:, 1] - home[0]).tolist(), (rows[:, 2] - home[1]).tolist()
            plt.plot(vx, vy, label="vehicle", marker="braille")
            xs, ys = xs + vx, ys + vy
        plt.xlim(*_span(xs, MIN_SPAN))
        plt.ylim(*_span(ys, MIN_SPAN))
        self.refresh()


class HeightPlot(_Plot):
    """Height above home against time."""

    title = "height [m] / time [s]"

    def show(self, st: OperatorState, track: np.ndarray) -> None:
        """Draw the height."""
        plt = self._start()
        rows = _decimate(track)
        if len(rows):
            h0 = st.home[2]
            refs = rows[~np.isnan(rows[:, 6])]
            if len(refs):
                plt.plot(
                    refs[:, 0].tolist(),
                    (refs[:, 6] - h0).tolist(),
                    label="reference",
                    marker="braille",
                )
            heights = (rows[:, 3] - h0).tolist()
            plt.plot(rows[:, 0].tolist(), heights, label="vehicle", marker="braille")
            plt.ylim(*_span(heights + (refs[:, 6] - h0).tolist(), MIN_SPAN / 2))
        self.refresh()


class ErrorPlot(_Plot):
    """Horizontal distance from the reference against time."""

    title = "tracking error [m] / time [s]"

    def show(self, st: OperatorState, track: np.ndarray) -> None:
        """Draw the error."""
        plt = self._start()
        rows = _decimate(track)
        rows = rows[~np.isnan(rows[:, 4])]
        if len(rows):
            error = np.hypot(rows[:, 1] - rows[:, 4], rows[:, 2] - rows[:, 5])
            plt.plot(rows[:, 0].tolist(), error.tolist(), marker="braille")
        self.refresh()
