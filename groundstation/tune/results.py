"""What `groundstation tune` found: the ultimate gain and period from the experiment's record,
the loop's first-order-plus-delay model fitted to it, every rule's gains and their predicted
step (`rules`), and the table printed in the terminal or, for scripts and the flight's
summary.json, the same as JSON (`as_json`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from groundstation.analysis.identification import fit_fopdt
from groundstation.tune.rules import (
    RULES,
    Decay,
    Gains,
    Oscillation,
    StepResponse,
    fit_p_loop,
    pid_from_rule,
    predicted_step,
    relay_oscillation,
    ultimate_from_sweep,
)
from groundstation.tune.sources import Relay

if TYPE_CHECKING:
    from groundstation.tune.runners import SweepRunner

__all__ = ["TuneResult", "analyse_relay", "analyse_sweep", "as_json", "tune_table"]

REACH = 1.1
"""The sweep's K_cr is taken only this far past the highest gain flown, unless that gain's
oscillation already died out more slowly than `SweepPlan.stop_rate`."""
DT_FIT = 0.02
"""[s] The sweep's record, resampled for its model's fit."""


@dataclass(frozen=True)
class TuneResult:
    """What the experiment found and what each rule makes of it."""

    oscillation: Oscillation
    model: tuple[float, float, float]
    """(gain, tau, delay) of the loop's plant, fitted to the experiment's record."""
    model_fit: float
    gains: dict[str, Gains]
    steps: dict[str, StepResponse]
    decays: tuple[Decay, ...] = ()
    """The sweep's free oscillations, gain by gain (none for the relay)."""


def _rules(
    osc: Oscillation,
    model: tuple[float, float, float],
    model_fit: float,
    loop: str,
    decays: tuple[Decay, ...] = (),
) -> TuneResult:
    """Every rule's gains, and their step predicted on the loop's `model`."""
    integrating = loop == "position"
    gains = {rule: pid_from_rule(rule, osc, model, integrating) for rule in RULES}
    steps = {rule: predicted_step(g, model, integrating) for rule, g in gains.items()}
    return TuneResult(osc, model, model_fit, gains, steps, decays)


def analyse_relay(relay: Relay) -> TuneResult:
    """K_cr, T_cr, the model fitted from the relay's command to the speed, and every rule's
    gains and predicted step (ValueError when the record shows no steady oscillation)."""
    plan = relay.plan
    t = np.asarray(relay.t)
    osc = relay_oscillation(t, np.asarray(relay.y), plan.amplitude, plan.hysteresis)
    grid = np.arange(t[0], t[-1], 0.05)
    fit = fit_fopdt(
        grid - grid[0],
        np.interp(grid, t, relay.u),
        np.interp(grid, t, relay.speed),  # the speed either way: the position is its integral
        trim=True,
        max_delay=3.0,
    )
    return _rules(osc, (fit.gain, fit.tau, fit.delay), fit.fit_percent, plan.loop)


def analyse_sweep(runner: SweepRunner) -> TuneResult:
    """K_cr and T_cr from the sweep's decays, the model from its kicks' responses
    (`tuning.fit_p_loop`), every rule's gains and predicted step (ValueError when the sweep
    found no ultimate gain)."""
    osc = ultimate_from_sweep(runner.decays)
    last = runner.decays[-1]
    if last.rate < -runner.plan.stop_rate and osc.k_cr > REACH * last.gain:
        raise ValueError(
            f"the sweep ended at gain {last.gain:g}, its oscillation still dying out at "
            f"{-last.rate:.2f} 1/s: a K_cr of {osc.k_cr:.2f} would be a guess"
        )
    grids = [np.arange(k.t[0], k.t[-1], DT_FIT) for k in runner.kicks]
    model, fit = fit_p_loop(
        [k.gain for k in runner.kicks],
        [np.interp(g, k.t, k.kick) for g, k in zip(grids, runner.kicks, strict=True)],
        [np.interp(g, k.t, k.y) for g, k in zip(grids, runner.kicks, strict=True)],
        DT_FIT,
    )
    return _rules(osc, model, fit, runner.plan.loop, tuple(runner.decays))


PAPER = {"speed": (0.4, 2.5)}
"""The paper's K_cr and T_cr (Sec. IV.B): only the speed loop's are given."""


def tune_table(
    found: TuneResult, rule: str, loop: str, applied: dict[str, float] | None = None
) -> str:
    """What the experiment found, each rule's gains and predicted step, in the terminal."""
    o = found.oscillation
    k, tau, delay = found.model
    spread = (
        f"K_cr +- {o.k_cr_sd:.3f}, T_cr +- {o.t_cr_sd:.2f} s (1 sd)"
        if math.isfinite(o.k_cr_sd)
        else f"T_cr +- {o.t_cr_sd:.2f} s (1 sd; K_cr's needs three gains)"
    )
    if found.decays:
        lines = [
            f"sweep: K_cr {o.k_cr:.3f}, T_cr {o.t_cr:.2f} s (from {o.periods} gains); {spread}",
            "  gain " + " ".join(f"{d.gain:>6.3f}" for d in found.decays),
            "  decay" + " ".join(f"{-d.rate:>6.3f}" for d in found.decays) + "  [1/s]",
            "  T    " + " ".join(f"{d.period:>6.2f}" for d in found.decays) + "  [s]",
        ]
    else:
        lines = [
            f"relay: K_cr {o.k_cr:.3f}, T_cr {o.t_cr:.2f} s ({o.periods} periods, amplitude "
            f"{o.amplitude:.3f}); {spread}",
        ]
    if loop in PAPER:
        kp, tp = PAPER[loop]
        lines.append(
            f"paper: K_cr {kp:g}, T_cr {tp:g} s: found {o.k_cr / kp - 1:+.0%} and "
            f"{o.t_cr / tp - 1:+.0%}"
        )
    lines.append(
        f"model: K {k:.3g}, tau {tau:.3g} s, L {delay:.3g} s (fit {found.model_fit:.0f} %)"
    )
    lines.append("rule            K_p      T_i [s]  T_d [s]  overshoot  rise [s]  settle [s]")
    for name, g in found.gains.items():
        s = found.steps[name]
        mark = "*" if name == rule else " "
        lines.append(
            f"{mark}{name:<14} {g.kp:<8.4g} {g.ti:<8.3g} {g.td:<8.3g} {s.overshoot:>6.0f} %"
            f"   {s.rise_time:<9.2f} {s.settling_time:.2f}"
        )
    if applied:
        lines.append(
            "applied (read back): " + ", ".join(f"{n} = {v:.4g}" for n, v in applied.items())
        )
    return "\n".join(lines)


def as_json(
    found: TuneResult, rule: str, loop: str, applied: dict[str, float] | None = None
) -> dict[str, Any]:
    """What `tune_table` shows, for scripts and the summary (NaN and infinity as null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    k, tau, delay = found.model
    steps = {
        name: {"overshoot": s.overshoot, "rise_time": s.rise_time, "settling_time": s.settling_time}
        for name, s in found.steps.items()
    }
    return clean(
        {
            "loop": loop,
            "method": "sweep" if found.decays else "relay",
            "rule": rule,
            "ultimate": asdict(found.oscillation),
            "paper": dict(zip(("k_cr", "t_cr"), PAPER[loop], strict=True))
            if loop in PAPER
            else None,
            "model": {"gain": k, "tau": tau, "delay": delay, "fit_percent": found.model_fit},
            "decays": [asdict(d) for d in found.decays],
            "gains": {name: asdict(g) for name, g in found.gains.items()},
            "steps": steps,
            "applied": applied or {},
        }
    )
