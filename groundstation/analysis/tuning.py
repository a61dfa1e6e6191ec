"""Controller tuning from a relay experiment: the ultimate gain and period, the PID rules,
and the step response the gains would give.

A relay of amplitude `d` (with hysteresis `eps`) closing the loop makes the output oscillate
at the frequency where the loop's phase is -180 degrees (Astrom and Hagglund's relay
feedback, the experiment that replaces Ziegler and Nichols' gain sweep without driving the
loop to its stability limit): the period is the ultimate period T_cr, and the describing
function gives the ultimate gain K_cr = 4 d / (pi sqrt(a^2 - eps^2)) for an oscillation of
amplitude a. The rules turn (K_cr, T_cr) into PID gains in the paper's form
u = K_p (e + 1/T_i int e + T_d de/dt): Ziegler-Nichols as the paper did, and Tyreus-Luyben,
gentler; SIMC (Skogestad) works from the loop's first-order-plus-delay model instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

__all__ = [
    "RULES",
    "Gains",
    "Oscillation",
    "StepResponse",
    "pid_from_rule",
    "predicted_step",
    "relay_oscillation",
]

RULES = ("zn", "tyreus-luyben", "simc")


@dataclass(frozen=True)
class Oscillation:
    """The relay's limit cycle: ultimate gain and period, and how steady it was."""

    k_cr: float
    t_cr: float
    amplitude: float
    periods: int
    spread: float
    """Relative spread of the periods (their standard deviation over the mean)."""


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
    return Oscillation(
        4.0 * d / (math.pi * math.sqrt(a * a - eps * eps)),
        t_cr,
        a,
        len(periods),
        float(np.std(periods) / t_cr),
    )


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
