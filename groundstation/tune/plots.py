"""`tune`'s figures, as PNG and PDF: the sweep's decay rate against the gain, with the line
that finds K_cr, and each rule's step response predicted on the loop's model."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only, no display needed

import matplotlib.pyplot as plt
import numpy as np

from groundstation.analysis.plots import save
from groundstation.tune.results import TuneResult

__all__ = ["plot_tune"]


def _decays(found: TuneResult) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    k = np.array([d.gain for d in found.decays])
    rate = np.array([-d.rate for d in found.decays])
    ax.plot(k, rate, "o", color="C0", label="decay rate at each gain")
    o = found.oscillation
    line = np.linspace(min(k.min(), o.k_cr), max(k.max(), o.k_cr), 50)
    slope = float(np.polyfit(k, rate, 1)[0])  # K_cr: from the last gain, at their slope
    ax.plot(
        line,
        rate[-1] + slope * (line - k[-1]),
        "--",
        color="C0",
        lw=1.0,
        label="their slope, from the last gain",
    )
    ax.axhline(0.0, color="0.5", lw=0.8)
    spread = f" +- {o.k_cr_sd:.3f}" if math.isfinite(o.k_cr_sd) else ""
    ax.axvline(o.k_cr, color="C3", lw=1.0, label=f"K_cr {o.k_cr:.3f}{spread}")
    if math.isfinite(o.k_cr_sd):
        ax.axvspan(o.k_cr - o.k_cr_sd, o.k_cr + o.k_cr_sd, color="C3", alpha=0.15)
    ax.set_xlabel("proportional gain [rad/(m/s)]")
    ax.set_ylabel("decay rate of the free oscillation [1/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Gain sweep: the oscillation dies out more slowly towards K_cr")
    return fig


def _steps(found: TuneResult, loop: str) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    for i, (rule, s) in enumerate(found.steps.items()):
        g = found.gains[rule]
        label = f"{rule}: K_p {g.kp:.3g}, T_i {g.ti:.3g} s, T_d {g.td:.3g} s"
        ax.plot(s.t, s.y, color=f"C{i}", lw=1.2, label=label)
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
    k, tau, delay = found.model
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{loop} response to a unit step [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"Predicted step responses on K {k:.3g}, tau {tau:.3g} s, L {delay:.3g} s")
    return fig


def plot_tune(found: TuneResult, loop: str, out: Path) -> list[Path]:
    """The figures into `out` (the decays only after a sweep); returns the PNGs."""
    written = []
    if len(found.decays) >= 2:
        written.append(save(_decays(found), out, "tune-decay"))
    written.append(save(_steps(found, loop), out, "tune-steps"))
    return written
