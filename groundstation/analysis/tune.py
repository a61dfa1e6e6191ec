"""`groundstation tune`: the relay experiment on a vehicle (the embedded simulator or one on
MAVLink), and the PID gains it gives (`tuning`).

The vehicle takes off and holds; then, in offboard, the ground station closes the loop to
tune through a relay: for the speed loop it streams an acceleration (a tilt of +-d) along
one axis from the sign of the measured speed, for the position loop a speed of +-d from the
sign of the position's offset, the other axes held. The vehicle's own loops do the rest, as
in flight. The oscillation that builds up gives K_cr and T_cr; the output and the relay's
command also give the loop's first-order-plus-delay model, on which each rule's gains are
tried (the predicted step response). The flight is a mission flown by the mission runner
(`RelayRunner`), so its checks are the missions': the geofence and speed limit, the mode,
the link; and a tilt or an excursion beyond the plan's limits aborts (divergence: hold,
then land), as Ctrl-C does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.analysis.identification import fit_fopdt
from groundstation.analysis.tuning import (
    RULES,
    Gains,
    Oscillation,
    StepResponse,
    pid_from_rule,
    predicted_step,
    relay_oscillation,
)
from groundstation.flight.player import TrajectoryPlayer
from groundstation.mission.runner import Abort, MissionRunner, Phase, Progress
from groundstation.mission.schema import Mission, parse_mission
from groundstation.session import Session
from groundstation.trajectories import Setpoint

__all__ = ["PARAMS", "RelayPlan", "RelayRunner", "TuneResult", "analyse_relay", "tune_mission"]

G = 9.81
TRIM_TIME = 3.0
"""Seconds the relay first holds still, learning the tilt that holds the vehicle."""
DRIFT_GAIN = math.radians(0.5)
"""[rad/m] The speed relay's bias per metre of drift: a spring with a period near 20 s, far
below the oscillation's frequency, so gusts do not carry the vehicle away."""
PARAMS = {
    "speed": ("HB_VEL_P", "HB_VEL_TI", "HB_VEL_TD"),
    "position": ("HB_POS_P", "HB_POS_TI", "HB_POS_TD"),
}
"""The vehicle's parameters of each loop's PID (K_p, T_i, T_d)."""


@dataclass(frozen=True)
class RelayPlan:
    """The experiment: which loop, along which axis, how hard, how long, and the limits
    that abort it."""

    loop: str = "speed"
    axis: str = "x"
    amplitude: float = math.radians(5.0)
    """The relay's amplitude: tilt [rad] for the speed loop, speed [m/s] for the position."""
    hysteresis: float = 0.05
    """[m/s] or [m]: the relay switches only past this, so sensor noise does not chatter."""
    duration: float = 40.0
    height: float = 3.0
    max_tilt: float = math.radians(20.0)
    max_excursion: float = 4.0
    """[m] from where the relay began."""

    def __post_init__(self) -> None:
        if self.loop not in PARAMS or self.axis not in ("x", "y"):
            raise ValueError("loop must be speed or position, axis x or y")
        limit = math.radians(8.0) if self.loop == "speed" else 1.0
        if not 0 < self.amplitude <= limit:
            unit = f"{math.degrees(limit):g} deg" if self.loop == "speed" else f"{limit:g} m/s"
            raise ValueError(f"the relay's amplitude must be within 0 and {unit}")
        if not 15.0 <= self.duration <= 300.0:
            raise ValueError("the relay must run 15 to 300 s")


def tune_mission(plan: RelayPlan, seed: int) -> Mission:
    """The mission the experiment flies: a take-off to the plan's height and a hold as long
    as the relay (the runner flies the relay instead of the hold)."""
    text = f"""
name = "tune_{plan.loop}"
description = "relay experiment on the {plan.loop} loop, axis {plan.axis}"
height = {plan.height}
[vehicle]
seed = {seed}
[safety]
geofence_radius = {plan.max_excursion + 6.0}
max_speed = 3.0
[[segment]]
type = "hover"
name = "relay"
duration = {plan.duration}
"""
    return parse_mission(text, f"<tune {plan.loop}>")


@dataclass
class Relay:
    """The relay as the streamer's source: each setpoint from the latest telemetry."""

    plan: RelayPlan
    runner: MissionRunner
    center: np.ndarray
    t: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    u: list[float] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    _out: float = 0.0
    _start: float | None = None
    _tilts: list[float] = field(default_factory=list)
    trim: float = 0.0
    """The tilt [rad] along the axis that held the vehicle still (against the wind) before
    the relay: the speed relay switches around it."""

    def _tilt(self, i: int) -> float:
        """The tilt along world axis i (small angles): the thrust's lean that way."""
        roll, pitch, yaw = self.runner.link.telemetry.euler_enu
        c, s = math.cos(yaw), math.sin(yaw)
        return c * pitch + s * roll if i == 0 else s * pitch - c * roll

    def setpoint(self, t: float) -> Setpoint:
        """The relay's command at t, the other axes held where the relay began; the first
        `TRIM_TIME` seconds hold still and learn the trim."""
        tel = self.runner.link.telemetry
        i = 0 if self.plan.axis == "x" else 1
        if self._start is None:
            self._start = t
        if t - self._start < TRIM_TIME:
            self._tilts.append(self._tilt(i))
            return Setpoint(self.center.copy(), np.zeros(3), np.zeros(3), 0.0)
        if self._tilts and self.plan.loop == "speed":
            self.trim = float(np.nanmean(self._tilts[len(self._tilts) // 2 :]))
            self._tilts = []
        speed = float(tel.vel_enu[i])
        y = speed if self.plan.loop == "speed" else float(tel.pos_enu[i] - self.center[i])
        d, eps = self.plan.amplitude, self.plan.hysteresis
        if not self._out:
            self._out = -d if y > 0 else d
        elif y > eps:
            self._out = -d
        elif y < -eps:
            self._out = d
        self.t.append(t)
        self.y.append(y)
        self.u.append(self._out)
        self.speed.append(speed)
        nan = math.nan
        pos = self.center.copy()
        vel = np.zeros(3)
        acc = np.zeros(3)
        pos[i] = vel[i] = nan
        if self.plan.loop == "speed":  # a slow spring keeps the relay where it began
            drift = DRIFT_GAIN * float(tel.pos_enu[i] - self.center[i])
            acc[i] = G * math.tan(self.trim - drift + self._out)
        else:
            vel[i], acc[i] = self._out, nan
        return Setpoint(pos, vel, acc, 0.0)


class RelayRunner(MissionRunner):
    """Flies the tune mission with the relay in place of its hold; then, still in the air,
    works out the gains and (`apply`) sets them by the parameter protocol, read back."""

    def __init__(
        self,
        mission: Mission,
        session: Session,
        progress: Progress,
        plan: RelayPlan,
        rule: str = "zn",
        apply: bool = False,
    ) -> None:
        super().__init__(mission, session, progress)
        self.plan = plan
        self.rule = rule
        self.apply = apply
        self.relay: Relay | None = None
        self.found: TuneResult | None = None
        self.problem = ""
        self.applied: dict[str, float] = {}

    def _fly_segments(self, player: TrajectoryPlayer) -> None:
        self._set_phase(Phase.FLYING)
        tel = self.link.telemetry
        relay = Relay(self.plan, self, player.reference(self.clock.now()).pos.copy())
        self.relay = relay
        self.streamer.set_source(relay.setpoint)
        end = player.t0 + self.mission.duration
        while self.clock.now() < end:
            self.check_flight()
            tilt = math.acos(min(1.0, math.cos(tel.euler_enu[0]) * math.cos(tel.euler_enu[1])))
            if tilt > self.plan.max_tilt:
                raise Abort(f"diverging: tilt {math.degrees(tilt):.0f} deg")
            off = float(np.linalg.norm(tel.pos_enu[:2] - relay.center[:2]))
            if off > self.plan.max_excursion:
                raise Abort(f"diverging: {off:.1f} m from where the relay began")
            t_path = player.path_time(self.clock.now())
            self.progress(Phase.FLYING, "relay", t_path, self.mission.duration, off)
            self.driver.step()
        self.streamer.set_source(player.reference)  # hold, then the runner lands
        try:
            self.found = analyse_relay(relay)
        except ValueError as exc:
            self.problem = str(exc)
            return
        if self.apply:
            gains = self.found.gains[self.rule]
            for name, value in zip(
                PARAMS[self.plan.loop], (gains.kp, gains.ti, gains.td), strict=True
            ):
                self.applied[name] = float(self.params.set(name, value))


@dataclass(frozen=True)
class TuneResult:
    """What the relay found and what each rule makes of it."""

    oscillation: Oscillation
    model: tuple[float, float, float]
    """(gain, tau, delay) of the loop's plant, fitted to the relay's record."""
    model_fit: float
    gains: dict[str, Gains]
    steps: dict[str, StepResponse]


def analyse_relay(relay: Relay) -> TuneResult:
    """K_cr, T_cr, the model and every rule's gains and predicted step (ValueError when the
    record shows no steady oscillation)."""
    plan = relay.plan
    t = np.asarray(relay.t)
    osc = relay_oscillation(t, np.asarray(relay.y), plan.amplitude, plan.hysteresis)
    u = np.asarray(relay.u)
    out = np.asarray(relay.speed)  # the speed either way: the position is its integral
    grid = np.arange(t[0], t[-1], 0.05)
    fit = fit_fopdt(
        grid - grid[0], np.interp(grid, t, u), np.interp(grid, t, out), trim=True, max_delay=3.0
    )
    model = (fit.gain, fit.tau, fit.delay)
    integrating = plan.loop == "position"
    gains = {rule: pid_from_rule(rule, osc, model, integrating) for rule in RULES}
    steps = {rule: predicted_step(g, model, integrating) for rule, g in gains.items()}
    return TuneResult(osc, model, fit.fit_percent, gains, steps)


PAPER = {"speed": (0.4, 2.5)}
"""The paper's K_cr and T_cr (Sec. IV.B): only the speed loop's are given."""


def tune_table(
    found: TuneResult, rule: str, loop: str, applied: dict[str, float] | None = None
) -> str:
    """What the relay found, each rule's gains and predicted step, in the terminal."""
    o = found.oscillation
    k, tau, delay = found.model
    lines = [
        f"relay: K_cr {o.k_cr:.3f}, T_cr {o.t_cr:.2f} s ({o.periods} periods, spread "
        f"{o.spread:.0%}, amplitude {o.amplitude:.3f})",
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
