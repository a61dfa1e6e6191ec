"""System identification of the paper's Sec. IV.A.1: fitting the rate subsystem C(s) of
eq. 11 (Table I) and the speed transfer function STF(s) of eq. 13 (Table II) to logged data.

Both are output-error fits (as Matlab's prediction-error method does for these model
structures): the model is simulated from the logged input and its parameters minimise the
squared difference to the logged output (scipy.optimize.least_squares, several starts). Each
parameter has a 95 % confidence interval from the fit's Jacobian, widened for residuals that
are correlated in time (effective samples n (1 - r) / (1 + r), r their lag-one correlation):
closed-loop flight data is never white; the quantile is Student's t of the effective
degrees of freedom. Pure functions on arrays; used by `groundstation
identify` on flight logs and by the simulator's calibration tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import t as student_t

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
    """y = K / (tau s + 1) e^(-L s) u, fitted; `rmse` in the output's unit."""

    gain: float
    tau: float
    delay: float
    rmse: float
    fit_percent: float
    """Matlab's fit: 100 (1 - |y - y_hat| / |y - mean(y)|)."""
    ci: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    """Half-widths of the 95 % confidence intervals of gain, tau and delay."""


@dataclass(frozen=True)
class RateFit:
    """Angular acceleration = K_a / (tau s + 1) u, fitted from rate commands and rates."""

    gain: float
    tau: float
    rmse: float
    fit_percent: float
    ci: tuple[float, float] = (math.nan, math.nan)
    """Half-widths of the 95 % confidence intervals of gain and tau."""


def _half_widths(result: object) -> tuple[float, ...]:
    """95 % confidence half-widths of a least-squares fit's parameters (NaN: not
    identifiable), widened for residuals correlated in time."""
    r = cast(Any, result)
    res, jac = np.asarray(r.fun), np.asarray(r.jac)
    n, p = jac.shape
    if n <= p + 1:
        return (math.nan,) * p
    rho = float(np.corrcoef(res[:-1], res[1:])[0, 1]) if np.std(res) > 0 else 0.0
    rho = min(max(rho if math.isfinite(rho) else 0.0, 0.0), 0.99)
    # at least p + 2 (a short stretch of a slow disturbance would otherwise leave none):
    # the t quantile of so few degrees of freedom widens the interval instead
    n_eff = max(p + 2.0, n * (1.0 - rho) / (1.0 + rho))
    s2 = float(res @ res) / (n - p)  # the residuals' variance; their correlation is n / n_eff
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2 * (n / n_eff)
    except np.linalg.LinAlgError:
        return (math.nan,) * p
    q = float(student_t.ppf(0.975, n_eff - p))  # 1.96 for many samples, 4.3 for two
    return tuple(float(q * math.sqrt(v)) if v >= 0 else math.nan for v in np.diag(cov))


def _first_order(u: np.ndarray, dt: float, gain: float, tau: float, y0: float) -> np.ndarray:
    """Exact ZOH response of K / (tau s + 1) to samples u, starting at y0."""
    a = np.exp(-dt / tau)
    y = np.empty_like(u)
    state = y0
    b = gain * (1.0 - a)
    for i, ui in enumerate(u):
        y[i] = state
        state = a * state + b * ui
    return y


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

    best = None
    scale = np.std(y) / max(np.std(u), 1e-12)
    lo, hi = [-np.inf, 1e-3, 0.0], [np.inf, max_tau, max_delay]
    if trim:
        lo, hi = [*lo, -1.0], [*hi, 1.0]
    for tau0 in (0.3, 1.0, 3.0):
        for delay0 in (0.1, 0.5, 1.0):
            start = [scale, tau0, delay0] + ([float(np.mean(u))] if trim else [])
            r = least_squares(residual, start, bounds=(lo, hi))
            if best is None or r.cost < best.cost:
                best = r
    assert best is not None  # nine starts were tried
    k, tau, delay = best.x[:3]
    y_hat = y + best.fun
    gain_ci, tau_ci, delay_ci = _half_widths(best)[:3]
    return FopdtFit(
        float(k),
        float(tau),
        float(delay),
        float(np.sqrt(np.mean(best.fun**2))),
        _fit_percent(y, y_hat),
        (gain_ci, tau_ci, delay_ci),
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
        return np.nan_to_num(out, nan=1e6, posinf=1e6, neginf=-1e6)  # an unstable guess

    best = None
    for gain0 in (5.0, 20.0, 60.0):
        for tau0 in (0.0005, 0.003, 0.02):
            r = least_squares(residual, [gain0, tau0], bounds=([0.1, 1e-4], [500.0, 0.5]))
            if best is None or r.cost < best.cost:
                best = r
    assert best is not None  # nine starts were tried
    gain, tau = best.x
    gain_ci, tau_ci = _half_widths(best)
    return RateFit(
        float(gain),
        float(tau),
        float(np.sqrt(np.mean(best.fun**2))),
        _fit_percent(rate, rate + best.fun),
        (gain_ci, tau_ci),
    )
