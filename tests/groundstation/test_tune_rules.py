"""The tuning's rules and fits, without a flight: the relay's analysis and the sweep's on
loops with a known ultimate gain, the damped-cosine and P-loop fits, the rules and the
step they predict, and the sweep's parts on stand-ins (its result, the kicks, the gains it
will not apply)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from groundstation.tune.plans import SweepPlan
from groundstation.tune.results import analyse_sweep
from groundstation.tune.rules import (
    Decay,
    Gains,
    Oscillation,
    fit_p_loop,
    free_oscillation,
    next_sweep_gain,
    pid_from_rule,
    predicted_step,
    relay_oscillation,
    ultimate_from_sweep,
)
from groundstation.tune.runners import ExperimentRunner
from groundstation.tune.sources import Kicks


def _relay_on_fopdt(k: float, tau: float, delay: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    dt, n = 0.001, 60_000
    lag = round(delay / dt)
    u = np.zeros(n + lag)
    y = np.zeros(n)
    out = 0.0
    for i in range(n):
        u[i + lag] = -d if out > 0 else d
        out += dt / tau * (k * u[i] - out)
        y[i] = out
    return np.arange(n) * dt, y


def test_the_relay_finds_a_known_ultimate_gain_and_period():
    k, tau, delay = 11.7, 1.6, 0.7  # the paper's mean STF (eq. 14)
    t, y = _relay_on_fopdt(k, tau, delay, d=0.05)
    osc = relay_oscillation(t, y, 0.05)
    # the exact ultimate point: atan(w tau) + w L = pi, K_cr = sqrt(1 + (w tau)^2) / k
    w = 2.0
    for _ in range(50):
        w -= (math.atan(w * tau) + w * delay - math.pi) / (tau / (1 + (w * tau) ** 2) + delay)
    assert osc.t_cr == pytest.approx(2 * math.pi / w, rel=0.05)
    # the describing function underestimates a delayed loop's ultimate gain (here by 16 %)
    assert osc.k_cr == pytest.approx(math.sqrt(1 + (w * tau) ** 2) / k, rel=0.20)
    assert osc.k_cr == pytest.approx(0.4, rel=0.25) and osc.t_cr == pytest.approx(2.5, rel=0.1)


def test_the_rules_and_the_predicted_step():
    osc = Oscillation(0.4, 2.5, 0.1, 10, 0.0)
    assert pid_from_rule("zn", osc) == Gains(0.24, 1.25, 0.3125)  # the paper's speed PID
    tl = pid_from_rule("tyreus-luyben", osc)
    assert tl.kp == pytest.approx(0.4 / 2.2) and tl.ti == pytest.approx(5.5)
    model = (11.7, 1.6, 0.7)
    simc = pid_from_rule("simc", model=model)
    gentle, zn = predicted_step(tl, model), predicted_step(pid_from_rule("zn", osc), model)
    assert gentle.overshoot < zn.overshoot and math.isfinite(zn.settling_time)
    assert predicted_step(simc, model).overshoot < 20
    with pytest.raises(ValueError, match="no sustained oscillation"):
        relay_oscillation(np.arange(100.0), np.zeros(100), 0.1)


def _ultimate_point(k: float, tau: float, delay: float) -> tuple[float, float]:
    """The exact (K_cr, T_cr) of a P loop on K e^(-L s) / (tau s + 1)."""
    w = 2.0
    for _ in range(50):
        w -= (math.atan(w * tau) + w * delay - math.pi) / (tau / (1 + (w * tau) ** 2) + delay)
    return math.sqrt(1 + (w * tau) ** 2) / k, 2 * math.pi / w


def _kicked_p_loop(gain: float, k: float, tau: float, delay: float):
    """A P loop on the FOPDT, kicked up and down as the sweep kicks, in a little noise:
    (the kicks, the response), every 0.02 s."""
    dt, lag, rng = 0.005, round(delay / 0.005), np.random.default_rng(1)
    kick, period, kicks = 0.3, 9.0, 4
    n = round(kicks * period / dt)
    t = np.arange(n) * dt
    u = np.zeros(n + lag)
    r = np.zeros(n)
    y = np.zeros(n)
    out = 0.0
    for i in range(n):
        k_i, phase = divmod(t[i], period)
        r[i] = kick * (-1.0 if int(k_i) % 2 else 1.0) if phase < 1.0 else 0.0
        u[i + lag] = gain * (r[i] - out)
        out += dt / tau * (k * u[i] - out) + 0.002 * rng.standard_normal()
        y[i] = out
    return r[::4], y[::4]


def _decay(gain: float, k: float, tau: float, delay: float) -> Decay:
    """The averaged free oscillation after the kicks, as the sweep fits it."""
    _, y = _kicked_p_loop(gain, k, tau, delay)
    free = [(-1.0 if j % 2 else 1.0) * y[j * 450 + 50 : (j + 1) * 450] for j in range(4)]
    return free_oscillation(np.arange(400) * 0.02, np.mean(free, axis=0), gain)


def test_a_damped_cosine_is_fitted_through_noise():
    t = np.arange(0.0, 8.0, 0.02)
    y = 0.5 * np.exp(-0.2 * t) * np.cos(2.5 * t + 0.4) + 0.03
    noisy = y + 0.02 * np.random.default_rng(0).standard_normal(len(t))
    d = free_oscillation(t, noisy, 0.3)
    assert d.rate == pytest.approx(-0.2, abs=0.03) and d.period == pytest.approx(
        2 * math.pi / 2.5, rel=0.02
    )
    assert d.amplitude == pytest.approx(0.5, rel=0.1) and d.gain == 0.3
    with pytest.raises(ValueError, match="no free oscillation"):
        free_oscillation(t, 0.3 * np.exp(-t), 0.3)  # a first-order decay has no cycle


def test_the_sweep_finds_a_known_ultimate_gain_and_period():
    k, tau, delay = 11.7, 1.6, 0.7  # the paper's mean STF (eq. 14): K_cr 0.36, T_cr 2.4 s
    k_exact, t_exact = _ultimate_point(k, tau, delay)
    decays = [_decay(0.15, k, tau, delay)]
    while decays[-1].rate < -0.15:
        gain = next_sweep_gain(decays, 1.2)
        assert gain < k_exact  # the sweep never goes past the ultimate gain
        decays.append(_decay(gain, k, tau, delay))
    osc = ultimate_from_sweep(decays)
    assert osc.k_cr == pytest.approx(k_exact, rel=0.05) and osc.t_cr == pytest.approx(
        t_exact, rel=0.05
    )
    assert osc.periods == len(decays) >= 3


@pytest.mark.parametrize("gains", [(0.15, 0.22, 0.3), (0.2, 0.25, 0.3, 0.34)])
def test_the_sweeps_model_is_fitted_through_its_kicks(gains):
    # the plant behind P loops at a few gains, from their kicks and responses alone: 1 s
    # kicks fix its delay and its gain at the loop's frequencies, K / tau, not K and tau
    # apart (a slow drift in the noise moves those)
    runs = [_kicked_p_loop(g, 11.7, 1.6, 0.7) for g in gains]
    (k, tau, delay), fit = fit_p_loop(list(gains), [r for r, _ in runs], [y for _, y in runs], 0.02)
    assert k / tau == pytest.approx(11.7 / 1.6, rel=0.05) and delay == pytest.approx(0.7, abs=0.05)
    assert fit > 75


def test_the_sweep_needs_a_rate_that_rises_with_the_gain():
    with pytest.raises(ValueError, match="two gains"):
        ultimate_from_sweep([Decay(0.2, -0.3, 2.5, 0.1)])
    with pytest.raises(ValueError, match="no ultimate gain in sight"):
        ultimate_from_sweep([Decay(0.2, -0.3, 2.5, 0.1), Decay(0.24, -0.4, 2.5, 0.1)])
    # a prediction it cannot make: the next gain is the last times the factor
    assert next_sweep_gain([Decay(0.2, -0.3, 2.5, 0.1)], 1.2) == pytest.approx(0.24)


def test_a_sweep_that_stops_far_below_its_ultimate_gain_is_no_result():
    # two gains, both still well damped: K_cr lies far beyond them
    stopped = SimpleNamespace(
        plan=SweepPlan("speed", "x"),
        decays=[Decay(0.2, -0.5, 2.5, 0.1), Decay(0.24, -0.45, 2.5, 0.1)],
        kicks=[],
    )
    with pytest.raises(ValueError, match=r"still dying out at 0\.45 1/s: a K_cr of 0\.60"):
        analyse_sweep(stopped)  # type: ignore[arg-type]


def test_no_gain_at_or_above_the_ultimate_is_applied():
    # SIMC works from the fitted model, which can be off: a K_p at K_cr is refused
    runner = SimpleNamespace(
        found=SimpleNamespace(
            gains={"simc": Gains(0.5, 2.0, 0.0)}, oscillation=Oscillation(0.4, 2.5, 0.1, 4, 0.0)
        ),
        apply=True,
        rule="simc",
        plan=SweepPlan("speed", "x"),
        applied={},
        refused="",
        params=SimpleNamespace(set=lambda *a: pytest.fail("a gain was set")),
        _check_abort=lambda: None,
    )
    ExperimentRunner._apply_gains(runner)  # type: ignore[arg-type]
    assert not runner.applied and runner.refused.startswith("not applied: simc's K_p 0.5")


def test_the_kicks_end_with_their_last_and_record_only_their_gain():
    plan = SweepPlan("speed", "x")
    tel = SimpleNamespace(vel_enu=np.zeros(3), pos_enu=np.zeros(3))
    kicks = Kicks(plan, SimpleNamespace(link=SimpleNamespace(telemetry=tel)), np.zeros(3), 0.0,
                  0.3, (0.0, 0.0))  # type: ignore[arg-type]  # fmt: skip
    times = np.arange(0.0, plan.rung_time + 20.0, 0.02)
    east = [kicks.setpoint(t).vel[0] for t in times]
    assert max(east) == pytest.approx(0.3) and min(east) == pytest.approx(-0.3)
    assert not any(east[i] for i in range(len(times)) if times[i] > plan.rung_time)
    assert kicks.t[-1] <= plan.rung_time and len(kicks.t) == len(kicks.kick)


def test_k_cr_and_t_cr_come_with_their_spread():
    line = [
        Decay(g, -0.5 + 1.25 * g + e, 2.4 + e, 0.1)
        for g, e in ((0.2, 0.01), (0.3, -0.02), (0.35, 0.01))
    ]
    osc = ultimate_from_sweep(line)
    assert osc.k_cr == pytest.approx(0.4, abs=0.03) and 0 < osc.k_cr_sd < 0.05
    assert osc.t_cr_sd == pytest.approx(np.std([2.41, 2.38, 2.41]))
    assert math.isnan(ultimate_from_sweep(line[:2]).k_cr_sd)  # no scatter seen in two
