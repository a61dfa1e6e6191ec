"""Controller tuning: the ultimate gain and period from a relay experiment or from a
proportional-gain sweep, the PID rules, and the step response the gains would give.

A relay of amplitude `d` (with hysteresis `eps`) closing the loop makes the output oscillate
at the frequency where the loop's phase is -180 degrees (Astrom and Hagglund's relay
feedback, the experiment that replaces Ziegler and Nichols' gain sweep without driving the
loop to its stability limit): the period is the ultimate period T_cr, and the describing
function gives the ultimate gain K_cr = 4 d / (pi sqrt(a^2 - eps^2)) for an oscillation of
amplitude a. The rules turn (K_cr, T_cr) into PID gains in the paper's form
u = K_p (e + 1/T_i int e + T_d de/dt): Ziegler-Nichols as the paper did, and Tyreus-Luyben,
gentler; SIMC (Skogestad) works from the loop's first-order-plus-delay model instead.

The sweep is Ziegler and Nichols' own experiment, as the paper flew it: the loop closed by a
proportional controller alone, kicked at rising gains; each free oscillation is fitted with
a damped cosine, and the ultimate gain is where its decay rate reaches zero: a short step on
from the last gain, along the rate's slope over all of them; the period is the last gain's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from itertools import pairwise

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

__all__ = [
    "RULES",
    "Decay",
    "Gains",
    "Oscillation",
    "StepResponse",
    "fit_p_loop",
    "free_oscillation",
    "next_sweep_gain",
    "pid_from_rule",
    "predicted_step",
    "relay_oscillation",
    "ultimate_from_sweep",
]

RULES = ("zn", "tyreus-luyben", "simc")


@dataclass(frozen=True)
class Oscillation:
    """The ultimate gain and period, and how steady what they came from was: the relay's
    limit cycle, or the sweep's last free oscillations."""

    k_cr: float
    t_cr: float
    amplitude: float
    periods: int
    """The relay's cycles, or the sweep's gains."""
    spread: float
    """The standard deviation of the periods over their mean: the relay's cycles', or the
    sweep's last gains'."""
    k_cr_sd: float = math.nan
    """[same unit as K_cr] K_cr's standard deviation: from the relay's cycles' amplitudes, or
    the sweep's line through its decay rates (NaN for a line through two gains)."""
    t_cr_sd: float = math.nan
    """[s] T_cr's: the periods' standard deviation (the relay's cycles, the sweep's last
    gains)."""


@dataclass(frozen=True)
class Decay:
    """A proportional loop's free oscillation after a kick: y = A e^(rate t) cos(w t + phi)."""

    gain: float
    rate: float
    """[1/s] Negative while the oscillation dies out; zero at the ultimate gain."""
    period: float
    amplitude: float


@dataclass(frozen=True)
class Gains:
    """PID gains in the paper's form."""

    kp: float
    ti: float
    td: float


@dataclass(frozen=True)
class StepResponse:
    """The predicted closed-loop unit step response."""

    t: np.ndarray
    y: np.ndarray
    overshoot: float  # [%]
    rise_time: float  # 10 to 90 % [s]
    settling_time: float  # within 5 % for good [s]


def relay_oscillation(
    t: np.ndarray, y: np.ndarray, d: float, eps: float = 0.0, skip: float = 0.4
) -> Oscillation:
    """The limit cycle in the output `y` of a relay experiment of amplitude `d` (the first
    `skip` of the record is the transient). ValueError when there is no steady cycle."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    keep = t >= t[0] + skip * (t[-1] - t[0])
    t, y = t[keep], y[keep] - float(np.mean(y[keep]))
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if len(up) < 4:
        raise ValueError(f"no sustained oscillation ({max(len(up) - 1, 0)} cycles seen)")
    crossings = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    periods = np.diff(crossings)
    amps = [0.5 * (y[a : b + 1].max() - y[a : b + 1].min()) for a, b in pairwise(up)]
    a = float(np.median(amps))
    if a <= eps:
        raise ValueError("the oscillation is inside the relay's hysteresis")
    t_cr = float(np.median(periods))
    k_cr = 4.0 * d / (math.pi * math.sqrt(a * a - eps * eps))
    # dK/da = -K a / (a^2 - eps^2): the cycles' amplitudes spread into K_cr
    k_sd = k_cr * a / (a * a - eps * eps) * float(np.std(amps))
    return Oscillation(
        k_cr, t_cr, a, len(periods), float(np.std(periods) / t_cr), k_sd, float(np.std(periods))
    )


def free_oscillation(t: np.ndarray, y: np.ndarray, gain: float) -> Decay:
    """The damped cosine (plus an offset) that fits the response `y` after a kick; ValueError
    when there is no oscillation in it."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    t = t - t[0]
    scale = float(np.max(np.abs(y - np.mean(y))))
    if len(t) < 20 or not scale > 0:
        raise ValueError("no free oscillation to fit")

    def residual(q: np.ndarray) -> np.ndarray:
        a, rate, w, phase, offset = q
        return a * np.exp(rate * t) * np.cos(w * t + phase) + offset - y

    fits = [
        least_squares(residual, [scale, -0.2, w0, phase, 0.0])
        for w0 in (1.5, 2.5, 4.0)
        for phase in (0.0, 1.6, 3.1, 4.7)
    ]
    best = min(fits, key=lambda f: f.cost)
    a, rate, w, _, _ = best.x
    fit = 1.0 - math.sqrt(2.0 * best.cost / max(float(np.sum((y - y.mean()) ** 2)), 1e-30))
    if abs(w) * (t[-1] - t[0]) < 2.0 * math.pi or fit < 0.3:
        raise ValueError(f"no free oscillation at gain {gain:g} (fit {fit:.0%})")
    return Decay(gain, float(rate), 2.0 * math.pi / abs(float(w)), abs(float(a)))


def ultimate_from_sweep(decays: list[Decay]) -> Oscillation:
    """K_cr where the decay rate reaches zero: from the last gain (the nearest to it), along
    the least-squares slope of the rate over every gain; T_cr the period at the last gain (it
    changes little near K_cr). ValueError with fewer than two gains, or a rate that does not
    rise with the gain."""
    if len(decays) < 2:
        raise ValueError("the sweep needs two gains at least")
    k = np.array([d.gain for d in decays])
    rates = np.array([d.rate for d in decays])
    slope, intercept = (float(c) for c in np.polyfit(k, rates, 1))
    if not slope > 0:
        raise ValueError(
            f"the oscillation did not die out more slowly at gain {k[-1]:g} than at "
            f"{k[0]:g}: no ultimate gain in sight"
        )
    last = decays[-1]
    periods = [d.period for d in decays[-3:]]
    return Oscillation(
        last.gain - last.rate / slope,
        last.period,
        last.amplitude,
        len(decays),
        float(np.std(periods) / np.mean(periods)),
        _k_cr_sd(k, rates, slope, intercept, last.rate),
        float(np.std(periods)),
    )


def _k_cr_sd(
    k: np.ndarray, rates: np.ndarray, slope: float, intercept: float, last: float
) -> float:
    """The standard deviation of K_cr = k_last - rate_last / slope: the scatter of the rates
    about their line, in the last rate and in the slope (NaN with two gains, no scatter to
    see)."""
    if len(k) < 3:
        return math.nan
    s2 = float(np.sum((rates - (slope * k + intercept)) ** 2)) / (len(k) - 2)
    var_slope = s2 / float(np.sum((k - k.mean()) ** 2))
    return math.sqrt(s2 / slope**2 + (last / slope**2) ** 2 * var_slope)


def fit_p_loop(
    gains: list[float], kicks: list[np.ndarray], responses: list[np.ndarray], dt: float
) -> tuple[tuple[float, float, float], float]:
    """The plant K e^(-L s) / (tau s + 1) whose proportional loop, at each of `gains`, answers
    the setpoint `kicks` as `responses` do (both sampled every `dt` s): ((K, tau, L), fit [%]).
    The sweep's model: fitted through its kicks, the one input that the gusts do not move,
    where an open-loop fit of the loop's own command would blame the plant for the feedback."""
    y = np.concatenate([r - np.mean(r) for r in responses])

    def closed_loop(k: float, tau: float, lag: int) -> np.ndarray:
        # x[n+1] = a x[n] + (1 - a) K u[n - lag], u = g (r - x): one IIR filter per gain
        a = math.exp(-dt / tau)
        runs = []
        for g, r in zip(gains, kicks, strict=True):
            b = (1.0 - a) * k * g
            num, den = np.zeros(lag + 2), np.zeros(lag + 2)
            num[lag + 1] = b
            den[0], den[1] = 1.0, -a
            den[lag + 1] += b
            x = lfilter(num, den, r)
            runs.append(x - np.mean(x))
        return np.concatenate(runs)

    @cache
    def best_at(lag: int) -> tuple[float, float, float]:
        fit = least_squares(
            lambda q: closed_loop(math.exp(q[0]), math.exp(q[1]), lag) - y, [math.log(10.0), 0.0]
        )
        return float(fit.cost), math.exp(fit.x[0]), math.exp(fit.x[1])

    lags = range(0, round(1.5 / dt) + 1, 5)
    coarse = min(lags, key=lambda lag: best_at(lag)[0])
    lag = min(range(max(0, coarse - 4), coarse + 5), key=lambda lag: best_at(lag)[0])
    _, k, tau = best_at(lag)
    residual = closed_loop(k, tau, lag) - y
    spread = max(float(np.linalg.norm(y)), 1e-30)
    return (k, tau, lag * dt), 100.0 * (1.0 - float(np.linalg.norm(residual)) / spread)


def next_sweep_gain(decays: list[Decay], factor: float, approach: float = 0.6) -> float:
    """The sweep's next gain: the last times `factor`, but no more than `approach` of the way
    to the ultimate gain predicted from every gain so far (`ultimate_from_sweep`), so that it
    stays below it; the last again once that is not above the last."""
    last = decays[-1].gain
    gain = last * factor
    try:
        k_cr = ultimate_from_sweep(decays).k_cr
    except ValueError:
        return gain
    return min(gain, last + approach * max(0.0, k_cr - last))


def pid_from_rule(
    rule: str,
    osc: Oscillation | None = None,
    model: tuple[float, float, float] | None = None,
    integrating: bool = False,
) -> Gains:
    """PID gains by `rule`: "zn" and "tyreus-luyben" from the oscillation, "simc" (a PI)
    from the model (gain, tau, delay) with the closed-loop time constant equal to the delay
    (for an `integrating` plant, the model times 1/s, its lag counted as delay: Skogestad's
    half rule)."""
    if rule in ("zn", "tyreus-luyben"):
        if osc is None:
            raise ValueError(f"rule {rule} needs the relay's oscillation")
        if rule == "zn":
            return Gains(0.6 * osc.k_cr, 0.5 * osc.t_cr, 0.125 * osc.t_cr)
        return Gains(osc.k_cr / 2.2, 2.2 * osc.t_cr, osc.t_cr / 6.3)
    if rule == "simc":
        if model is None:
            raise ValueError("rule simc needs the loop's model")
        k, tau, delay = model
        if integrating:
            theta = delay + tau
            tc = max(theta, 0.05)
            return Gains(1.0 / (k * (tc + theta)), 4.0 * (tc + theta), 0.0)
        tc = max(delay, 0.05)
        return Gains(tau / (k * (tc + delay)), min(tau, 4.0 * (tc + delay)), 0.0)
    raise ValueError(f"rule must be one of {', '.join(RULES)}, not {rule!r}")


def predicted_step(
    gains: Gains,
    model: tuple[float, float, float],
    integrating: bool = False,
    duration: float = 20.0,
    dt: float = 0.005,
) -> StepResponse:
    """The unit step response of the PID on the model K e^(-L s) / (tau s + 1) (times 1/s
    when `integrating`: the position loop's plant is the speed loop and an integrator)."""
    k, tau, delay = model
    n = int(duration / dt)
    lag = max(0, round(delay / dt))
    u_hist = np.zeros(n + lag + 1)
    y = np.zeros(n)
    x = out = integral = 0.0
    prev_e = 1.0
    a = math.exp(-dt / tau)
    for i in range(n):
        e = 1.0 - out
        integral += e * dt
        deriv = (e - prev_e) / dt if i else 0.0
        prev_e = e
        u_hist[i + lag] = gains.kp * (e + integral / gains.ti + gains.td * deriv)
        x = a * x + (1.0 - a) * k * u_hist[i]
        out = out + x * dt if integrating else x
        y[i] = out
        if not math.isfinite(out) or abs(out) > 1e6:
            y[i:] = np.nan
            break
    t = np.arange(n) * dt
    return StepResponse(t, y, *_step_figures(t, y))


def _step_figures(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    if not np.all(np.isfinite(y)):
        return math.inf, math.nan, math.inf
    overshoot = max(0.0, float(y.max()) - 1.0) * 100.0
    r10, r90 = np.argmax(y >= 0.1), np.argmax(y >= 0.9)
    rise = float(t[r90] - t[r10]) if y.max() >= 0.9 else math.nan
    outside = np.nonzero(np.abs(y - 1.0) > 0.05)[0]
    settle = float(t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(t) else math.inf
    return overshoot, rise, settle if len(outside) else 0.0
