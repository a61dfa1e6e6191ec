"""`groundstation identify`: the paper's Tables I and II from a flight log.

The speed loop (Table II): STF(s) = K_s / (tau_s s + 1) e^(-L s) from attitude to speed, per
horizontal axis of the vehicle's heading: `x` is the forward speed against the pitch (nose
down positive), `y` the rightward speed against the roll (right side down positive). The
rate loop (Table I): C(s) = K_a / (tau_m s + 1) from the rate setpoints (ATTITUDE_TARGET) and
the body rates, around the known rate P gain (the log's HB_RATE_P, or given), per axis
`roll` or `pitch`. Both by output error (`identification`), on the closed-loop data of a
flight as the paper's experiments were: only what the log holds.

The stretches fitted: the mission's `excite` segments where the log has a mission, else
every segment (or stretch flown in OFFBOARD) long enough whose input moves enough. Each row
of the table is one stretch and one axis, with the fit, a 95 % interval per parameter
(`intervals`), each judged against the paper's range by its interval, and the residuals'
whiteness; `plot_rows` draws each fit against the measured output.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from groundstation.analysis.flight_data import FlightData, LogError, load_flight
from groundstation.analysis.identification import fit_fopdt, fit_rate_subsystem
from groundstation.analysis.intervals import Interval, Whiteness
from groundstation.analysis.segments import Segment, find_segments

__all__ = ["IdentRow", "identify_data", "identify_log", "plot_rows", "rows_table", "twin_params"]

SPEED_AXES = ("x", "y")
RATE_AXES = ("roll", "pitch")
SPEED_DT = 0.1
"""[s] The speed loop is fitted at 10 Hz: its time constants are a second, the delay is
interpolated, and a 10-minute log fits in a second."""
SHORTEST = 8.0
"""Seconds: a stretch shorter than this is not fitted."""
MOVES = {"speed": math.radians(0.5), "rate": math.radians(2.0)}
"""The input's standard deviation (attitude [rad], rate setpoint [rad/s]) a stretch needs."""
TABLES = {
    "speed": {"gain": (6.13, 19.61), "tau": (0.63, 2.69), "delay": (0.47, 0.84)},
    "rate": {"gain": (13.05, 32.30), "tau": (0.001, 0.001)},
}
"""The paper's ranges (Tables II and I), for the table's comparison column."""


UNITS = {
    "speed": {"gain": "m/s/rad", "tau": "s", "delay": "s", "gain/tau": "m/s^2/rad", "trim": "deg"},
    "rate": {"gain": "rad/s^2", "tau": "s"},
}
"""Each loop's parameters and their units (K_a's per unit of the rate loop's output)."""
SHOWN = {"trim": math.degrees(1.0)}
"""Parameters shown in another unit than fitted (the trim, fitted in radians)."""


@dataclass(frozen=True)
class IdentRow:
    """One fit: a stretch of the log, an axis, the parameters with their 95 % intervals, the
    residuals' whiteness, and the signals (for the plot of measured against model)."""

    stretch: str
    loop: str
    axis: str
    start: float
    end: float
    params: dict[str, float]
    intervals: dict[str, Interval]
    fit_percent: float
    rmse: float
    whiteness: Whiteness | None
    t: np.ndarray
    measured: np.ndarray
    model: np.ndarray

    def paper(self) -> dict[str, str]:
        """Each parameter of the paper's table judged by its interval: "inside" the paper's
        range, "outside" it, "overlaps" it, or "unidentified" (the rate loop's tau is not
        judged: 1 ms cannot be seen in 50 Hz telemetry)."""
        ranges = TABLES[self.loop]
        names = ("gain",) if self.loop == "rate" else tuple(ranges)
        return {n: self.intervals[n].judge(*ranges[n]) for n in names}

    def verdict(self) -> str:
        """The row against the paper: the worst of its parameters' verdicts."""
        said = self.paper().values()
        for word in ("unidentified", "outside", "overlaps"):
            if word in said:
                return word
        return "inside"

    def as_dict(self) -> dict[str, object]:
        """For JSON (NaN as null); units in UNITS, the trim in radians."""

        def clean(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "stretch": self.stretch,
            "loop": self.loop,
            "axis": self.axis,
            "start": self.start,
            "end": self.end,
            "params": {k: clean(v) for k, v in self.params.items()},
            "ci95": {k: iv.as_list() for k, iv in self.intervals.items()},
            "fit_percent": self.fit_percent,
            "rmse": self.rmse,
            "paper": self.paper(),
            "whiteness": asdict(self.whiteness) if self.whiteness else None,
        }


def _grid(data: FlightData, start: float, end: float, dt: float | None = None) -> np.ndarray:
    """A uniform time grid over [start, end]: every `dt` seconds, or at the attitude's
    sample rate."""
    t = data.att.between(start, end).t
    if len(t) < 10:
        return np.zeros(0)
    step = dt if dt is not None else float(np.median(np.diff(t)))
    return np.arange(t[0], t[-1], max(step, 1e-3))


def _speed_signals(data: FlightData, t: np.ndarray, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """(tilt input [rad], speed along the heading's axis [m/s]) at times t."""
    att, vel = data.att.at(t), data.vel.at(t)
    yaw = att[:, 2]
    if axis == "x":
        return att[:, 1], vel[:, 0] * np.cos(yaw) + vel[:, 1] * np.sin(yaw)
    return att[:, 0], vel[:, 0] * np.sin(yaw) - vel[:, 1] * np.cos(yaw)


def _stretches(data: FlightData, mission: Path | None) -> list[Segment]:
    segments, _, _ = find_segments(data, mission)
    excite = [s for s in segments if s.kind == "excite"]
    if excite:
        return excite
    long = [s for s in segments if s.duration >= SHORTEST]
    if long:
        return long
    spans = data.offboard_spans() or [(0.0, data.end)]
    return [Segment(f"offboard {i + 1}", "offboard", a, b) for i, (a, b) in enumerate(spans)]


def _excited(seg: Segment, axes: tuple[str, ...], data: FlightData) -> tuple[str, ...]:
    """The axes to fit on a stretch: an `excite` segment's own (the one whose input moves
    most: the heading may turn the mission's axis), every one otherwise."""
    if seg.kind != "excite" or len(axes) == 1:
        return axes
    t = _grid(data, seg.start, seg.end, SPEED_DT)
    if len(t) < 2:
        return axes
    if axes == SPEED_AXES:
        spread = [np.nanstd(_speed_signals(data, t, a)[0]) for a in axes]
    else:
        sp = data.rate_sp.at(t)
        spread = [np.nanstd(sp[:, i]) for i in range(len(axes))]
    return (axes[int(np.argmax(spread))],)


def _fit_speed(data: FlightData, seg: Segment, axis: str) -> IdentRow | None:
    t = _grid(data, seg.start, seg.end, SPEED_DT)
    if len(t) < SHORTEST / SPEED_DT:
        return None
    u, y = _speed_signals(data, t, axis)
    ok = np.isfinite(u) & np.isfinite(y)
    if ok.mean() < 0.95 or np.std(u[ok]) < MOVES["speed"]:
        return None
    t, u, y = t[ok], u[ok], y[ok]
    f = fit_fopdt(t - t[0], u, y, trim=True)
    params = {"gain": f.gain, "tau": f.tau, "delay": f.delay, "gain/tau": f.gain / f.tau}
    return IdentRow(
        seg.name,
        "speed",
        axis,
        seg.start,
        seg.end,
        params | {"trim": f.trim},
        f.intervals,
        f.fit_percent,
        f.rmse,
        f.whiteness,
        t,
        y,
        f.model,
    )


def _fit_rate(data: FlightData, seg: Segment, axis: str, k_rp: float) -> IdentRow | None:
    t = _grid(data, seg.start, seg.end)
    if len(t) < SHORTEST * 5:
        return None
    col = RATE_AXES.index(axis)
    sp, rate = data.rate_sp.at(t)[:, col], data.rates.at(t)[:, col]
    ok = np.isfinite(sp) & np.isfinite(rate)
    if ok.mean() < 0.95 or np.std(sp[ok]) < MOVES["rate"]:
        return None
    t, sp, rate = t[ok], sp[ok], rate[ok]
    f = fit_rate_subsystem(t - t[0], sp, rate, k_rp)
    return IdentRow(
        seg.name,
        "rate",
        axis,
        seg.start,
        seg.end,
        {"gain": f.gain, "tau": f.tau},
        f.intervals,
        f.fit_percent,
        f.rmse,
        f.whiteness,
        t,
        rate,
        f.model,
    )


def identify_log(
    path: Path,
    loop: str,
    axis: str | None = None,
    mission: Path | None = None,
    k_rp: float | None = None,
) -> list[IdentRow]:
    """Every fit of `loop` ("speed" or "rate") on the log, per stretch and axis; a
    `LogError` (one line) when the log lacks what the loop needs or no stretch has enough
    excitation."""
    return identify_data(load_flight(path), loop, axis, mission, k_rp)


def identify_data(
    data: FlightData,
    loop: str,
    axis: str | None = None,
    mission: Path | None = None,
    k_rp: float | None = None,
) -> list[IdentRow]:
    """`identify_log` on a log already read (or a flight replayed, `replay`)."""
    path = data.path
    axes = (axis,) if axis else (SPEED_AXES if loop == "speed" else RATE_AXES)
    if loop == "speed":
        data.require("att", "vel")
    else:
        data.require("att", "rates", "rate_sp")
        if k_rp is None:
            k_rp = data.params.get("HB_RATE_P")
        if k_rp is None:
            raise LogError(f"{path}: no HB_RATE_P in the log: give the rate P gain (--k-rp)")
    gain = float(k_rp) if k_rp is not None else math.nan
    rows = []
    for seg in _stretches(data, mission):
        for ax in _excited(seg, axes, data):
            row = _fit_speed(data, seg, ax) if loop == "speed" else _fit_rate(data, seg, ax, gain)
            if row is not None:
                rows.append(row)
    if not rows:
        need = f"{SHORTEST:g} s with the input moving by {math.degrees(MOVES[loop]):g} deg"
        raise LogError(
            f"{path}: no stretch to fit the {loop} loop on ({need}): fly an excite mission"
        )
    return rows


REDUCED_KEYS = {"gain": "speed_gain", "tau": "speed_tau", "delay": "speed_delay"}
"""The speed loop's parameters by their names in the reduced model's [reduced] table
(`sim.reduced.ReducedParams`, which the ground station does not import: a test holds the
two together)."""


def twin_params(rows: list[IdentRow]) -> tuple[dict[str, float], list[IdentRow]]:
    """The reduced model's speed loop from the speed fits: each parameter's mean over the
    fits whose gain, time constant and delay are all identified (as the paper's eq. 14 is
    the mean of Table II), by the [reduced] table's names, and those fits; `ValueError`
    (one line) when no fit is."""
    good = [
        r
        for r in rows
        if r.loop == "speed"
        and all(r.intervals[n].identified and r.params[n] > 0 for n in REDUCED_KEYS)
    ]
    if not good:
        raise ValueError(
            f"none of the {len(rows)} fits identifies gain, tau and delay together: "
            "no model to write (fly an excite mission, identify_speed_chirp.toml)"
        )
    values = {key: float(np.mean([r.params[n] for r in good])) for n, key in REDUCED_KEYS.items()}
    return values, good


def _estimate(row: IdentRow, name: str) -> str:
    """A parameter and its interval [low, high], in its shown unit."""
    k = SHOWN.get(name, 1.0)
    iv = row.intervals[name]
    if not iv.identified:
        return f"{row.params[name] * k:.3g} (not identifiable)"
    return f"{row.params[name] * k:.3g} [{iv.low * k:.3g}, {iv.high * k:.3g}]"


def rows_table(rows: list[IdentRow]) -> str:
    """The fits as a table like the paper's, each parameter with its 95 % interval, judged
    against the paper's range by that interval; then each fit's residuals."""
    loop = rows[0].loop
    names = list(UNITS[loop])
    head = ["stretch", "axis", *(f"{n} [{UNITS[loop][n]}]" for n in names), "fit [%]", "paper"]
    lines = []
    for r in rows:
        cells = [r.stretch, r.axis, *(_estimate(r, n) for n in names)]
        cells += [f"{r.fit_percent:.0f}", r.verdict()]
        lines.append(cells)
    widths = [max(len(h), *(len(c[i]) for c in lines)) for i, h in enumerate(head)]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip()]
    out += [
        "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()
        for cells in lines
    ]
    table = "Table II" if loop == "speed" else "Table I"
    ref = ", ".join(f"{n} {lo:g}-{hi:g}" for n, (lo, hi) in TABLES[loop].items())
    out.append(
        f"(95 % intervals; paper: the intervals against {table}'s ranges, {ref}: inside, "
        "overlaps, outside)"
    )
    out += [f"{r.stretch} {r.axis}: {r.whiteness.text()}" for r in rows if r.whiteness]
    return "\n".join(out) + "\n"


def plot_rows(rows: list[IdentRow], out: Path) -> list[Path]:
    """Each fit's measured output against its model's, with the residuals' autocorrelation
    (`plots.plot_fit`), into `out`; returns the PNG files."""
    from groundstation.analysis.plots import plot_fit  # noqa: PLC0415 - matplotlib when asked

    label = {"speed": "speed along the axis [m/s]", "rate": "body rate [rad/s]"}
    written = []
    for r in rows:
        name = f"identify-{r.loop}-{r.stretch}-{r.axis}".replace(" ", "_")
        title = f"{r.loop} loop, {r.stretch}, axis {r.axis}: fit {r.fit_percent:.0f} %"
        written.append(plot_fit(name, r.t, r.measured, r.model, label[r.loop], title, out))
    return written
