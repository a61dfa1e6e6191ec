"""System identification of the paper's Sec. IV.A.1: fitting the rate subsystem C(s) of
eq. 11 (Table I) and the speed transfer function STF(s) of eq. 13 (Table II) to logged data.

Both are output-error fits (as Matlab's prediction-error method does for these model
structures): the model is simulated from the logged input and its parameters minimise the
squared difference to the logged output (scipy.optimize.least_squares, several starts). Each
parameter has a 95 % interval that allows for residuals correlated in time, on its logarithm
where its sign is fixed (`intervals`), and each fit says how white its residuals are. Pure
functions on arrays; used by `groundstation identify` on flight logs, by `tune` and by the
simulator's calibration tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from groundstation.analysis.intervals import (
    Interval,
    Spread,
    Whiteness,
    fit_intervals,
    ratio_interval,
    whiteness,
)

__all__ = [
    "FopdtFit",
    "RateFit",
    "fit_fopdt",
    "fit_rate_subsystem",
    "simulate_fopdt",
    "simulate_rate_loop",
]


@dataclass(frozen=True)
class FopdtFit:
    """y = K / (tau s + 1) e^(-L s) (u - trim), fitted; `rmse` in the output's unit."""

    gain: float
    tau: float
    delay: float
    rmse: float
    fit_percent: float
    """Matlab's fit: 100 (1 - |y - y_hat| / |y - mean(y)|)."""
    trim: float = math.nan
    """The input that holds the output still (fitted with `trim`, else NaN)."""
    intervals: dict[str, Interval] = field(default_factory=dict)
    """95 % intervals of gain, tau, delay, trim (when fitted) and gain/tau (K/tau, the
    acceleration per unit input: sharp where K and tau trade along a ridge)."""
    whiteness: Whiteness | None = None
    model: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The model's output at the samples, for a plot against the measured."""


@dataclass(frozen=True)
class RateFit:
    """Angular acceleration = K_a / (tau s + 1) u, fitted from rate commands and rates."""

    gain: float
    tau: float
    rmse: float
    fit_percent: float
    intervals: dict[str, Interval] = field(default_factory=dict)
    """95 % intervals of gain and tau."""
    whiteness: Whiteness | None = None
    model: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class _Fit:
    x: np.ndarray
    intervals: list[Interval]
    spread: Spread | None
    rmse: float
    fit_percent: float
    whiteness: Whiteness
    model: np.ndarray


def _best_fit(
    residual: Callable[[np.ndarray], np.ndarray],
    starts: list[list[float]],
    bounds: tuple[list[float], list[float]],
    y: np.ndarray,
    signed: tuple[bool, ...],
) -> _Fit:
    """The least-squares fit from the best of `starts`, with its intervals (`signed`: which
    parameters may take either sign) and its residuals' whiteness."""
    best: Any = None
    for start in starts:
        r = least_squares(residual, start, bounds=bounds)
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None  # starts is never empty
    res = np.asarray(best.fun)
    intervals, spread = fit_intervals(best.x, best.jac, res, signed, best.active_mask != 0)
    return _Fit(
        best.x,
        intervals,
        spread,
        float(np.sqrt(np.mean(res**2))),
        _fit_percent(y, y + res),
        whiteness(res),
        y + res,
    )


def _first_order(u: np.ndarray, dt: float, gain: float, tau: float, y0: float) -> np.ndarray:
    """Exact ZOH response of K / (tau s + 1) to samples u, starting at y0:
    y[0] = y0, y[i + 1] = a y[i] + K (1 - a) u[i]."""
    a = math.exp(-dt / tau)
    y, _ = lfilter([0.0, gain * (1.0 - a)], [1.0, -a], u, zi=[y0])
    return np.asarray(y)


def simulate_fopdt(
    t: np.ndarray, u: np.ndarray, gain: float, tau: float, delay: float, y0: float = 0.0
) -> np.ndarray:
    """Response of K / (tau s + 1) e^(-L s) to u sampled at uniform times t."""
    dt = float(t[1] - t[0])
    u_late = np.interp(t - delay, t, u, left=u[0])
    return _first_order(u_late, dt, gain, tau, y0)


def _fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    spread = np.linalg.norm(y - y.mean())
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread)) if spread > 0 else 0.0


def fit_fopdt(
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    *,
    max_delay: float = 2.0,
    max_tau: float = 20.0,
    trim: bool = False,
) -> FopdtFit:
    """Fit K, tau, L of eq. 13 to input u (attitude [rad]) and output y (speed [m/s]).

    `t` must be uniformly sampled; y's first sample is taken as the initial condition.
    `trim`: the input holds the output still at an unknown offset (in wind, a tilt that
    holds the vehicle against it), fitted too.
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    if len(t) < 10 or not (len(t) == len(u) == len(y)):
        raise ValueError("need at least 10 samples of t, u and y of equal length")

    def residual(p: np.ndarray) -> np.ndarray:
        bias = p[3] if trim else 0.0
        return simulate_fopdt(t, u - bias, p[0], p[1], p[2], y[0]) - y

    scale = np.std(y) / max(np.std(u), 1e-12)
    lo, hi = [-np.inf, 1e-3, 0.0], [np.inf, max_tau, max_delay]
    if trim:
        lo, hi = [*lo, -1.0], [*hi, 1.0]
    starts = [
        [scale, tau0, delay0] + ([float(np.mean(u))] if trim else [])
        for tau0 in (0.3, 1.0, 3.0)
        for delay0 in (0.1, 0.5, 1.0)
    ]
    names = ("gain", "tau", "delay", "trim")[: 4 if trim else 3]
    f = _best_fit(residual, starts, (lo, hi), y, (False, False, False, True)[: len(names)])
    intervals = dict(zip(names, f.intervals, strict=True))
    intervals["gain/tau"] = ratio_interval(f.x, f.spread, 0, 1)
    return FopdtFit(
        float(f.x[0]),
        float(f.x[1]),
        float(f.x[2]),
        f.rmse,
        f.fit_percent,
        float(f.x[3]) if trim else math.nan,
        intervals,
        f.whiteness,
        f.model,
    )


def simulate_rate_loop(
    t: np.ndarray,
    rate_sp: np.ndarray,
    k_rp: float,
    gain: float,
    tau: float,
    rate0: float = 0.0,
    dt_sim: float = 1e-3,
) -> np.ndarray:
    """Closed rate loop of Fig. 4: rate P (K_rp) around K_a / (s (tau s + 1)), simulated at
    `dt_sim` from the rate setpoint (held between samples) and sampled at times t."""
    sub = max(1, round((t[1] - t[0]) / dt_sim))
    h = (t[1] - t[0]) / sub
    a = np.exp(-h / tau)
    out = np.empty(len(t))
    om, acc = rate0, 0.0
    for i, sp in enumerate(rate_sp):
        out[i] = om
        for _ in range(sub):
            u = k_rp * (sp - om)
            om += acc * h
            acc = a * acc + (1.0 - a) * gain * u
    return out


def fit_rate_subsystem(
    t: np.ndarray, rate_sp: np.ndarray, rate: np.ndarray, k_rp: float
) -> RateFit:
    """Fit K_a, tau of C(s) (eq. 11) from rate setpoints and measured rates of the closed
    rate loop with the known P gain `k_rp`, as the paper did ("references and responses for
    the rate loop"). Simulating the closed loop from the reference never drifts, unlike the
    integrating open loop.
    """
    t = np.asarray(t, float)
    rate_sp = np.asarray(rate_sp, float)
    rate = np.asarray(rate, float)

    def residual(p: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            out = simulate_rate_loop(t, rate_sp, k_rp, p[0], p[1], rate[0]) - rate
        # an unstable guess: large, but never so large that its square overflows
        return np.clip(np.nan_to_num(out, nan=1e6), -1e6, 1e6)

    starts = [[g0, tau0] for g0 in (5.0, 20.0, 60.0) for tau0 in (0.0005, 0.003, 0.02)]
    f = _best_fit(residual, starts, ([0.1, 1e-4], [500.0, 0.5]), rate, (False, False))
    return RateFit(
        float(f.x[0]),
        float(f.x[1]),
        f.rmse,
        f.fit_percent,
        dict(zip(("gain", "tau"), f.intervals, strict=True)),
        f.whiteness,
        f.model,
    )
