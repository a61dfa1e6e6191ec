"""`groundstation tune`: the Ziegler-Nichols experiment on a vehicle (the embedded simulator
or one on MAVLink), and the PID gains it gives (`tuning`).

The vehicle takes off and holds; then, in offboard, one of two experiments finds the loop's
ultimate gain and period:
- the sweep (the paper's, for the speed loop): the speed loop runs as a proportional
  controller alone (its T_i at the maximum, T_d 0), kicked by its setpoint at rising gains
  until its oscillation barely dies out; its gains are put back before the vehicle lands,
  however the flight ends while the link holds (a lost link leaves them to the runner, and
  `tune` names them);
- the relay: the ground station closes the loop through a relay, for the speed loop an
  acceleration (a tilt of +-d) from the sign of the measured speed, for the position loop a
  speed of +-d from the sign of the offset. Its round trip over the link adds a delay that
  the vehicle's own loop does not have, so it finds a lower gain and a longer period.
The other axes are held. The record also gives the loop's first-order-plus-delay model, on
which each rule's gains are tried (the predicted step response): fitted from the relay's
command to the speed, or through the sweep's kicks to the speed. The flight is a mission
flown by the mission runner, so its checks are the missions': the geofence and speed limit,
the mode, the link; and a tilt, a swing or an excursion beyond the plan's limits aborts
(divergence: hold, then land), as Ctrl-C does.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.analysis.identification import fit_fopdt
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.session import Session
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import CommandError, LinkLost, LinkState
from groundstation.mission.runner import Abort, MissionRunner, Phase, Progress
from groundstation.mission.schema import Mission, parse_mission
from groundstation.trajectories import Setpoint
from groundstation.tune.rules import (
    RULES,
    Decay,
    Gains,
    Oscillation,
    StepResponse,
    fit_p_loop,
    free_oscillation,
    next_sweep_gain,
    pid_from_rule,
    predicted_step,
    relay_oscillation,
    ultimate_from_sweep,
)

__all__ = [
    "PARAMS",
    "ExperimentRunner",
    "RelayPlan",
    "RelayRunner",
    "SweepPlan",
    "SweepRunner",
    "TuneResult",
    "analyse_relay",
    "analyse_sweep",
    "tune_mission",
    "tune_plan",
    "tune_table",
]

log = logging.getLogger(__name__)

G = 9.81
TRIM_TIME = 3.0
"""[s] The experiment first holds still this long, learning from its second half the tilt
that holds the vehicle against the wind (`held_tilt`)."""
DRIFT_GAIN = math.radians(1.0)
"""[rad/m] The speed relay's bias per metre of drift: a spring with a period near 15 s, far
below the oscillation's frequency, so gusts do not carry the vehicle away."""
PARAMS = {
    "speed": ("HB_VEL_P", "HB_VEL_TI", "HB_VEL_TD"),
    "position": ("HB_POS_P", "HB_POS_TI", "HB_POS_TD"),
}
"""The vehicle's parameters of each loop's PID (K_p, T_i, T_d)."""


KICK_TIME = 1.0
"""[s] How long each of the sweep's kicks holds the setpoint off."""
SPRING = 0.1
"""[1/s] The speed sweep's pull back to where it began, per metre: slow beside the
oscillation (2.5 rad/s), so it holds the vehicle against the wind without shaping the loop."""
SWING = 4.0
"""The sweep aborts once the vehicle's speed, on either axis, is this many kicks: the gain
is past critical."""
INTEGRAL_LIMIT = "HB_VEL_IMAX"
"""The speed PID's integral limit, 0 during the sweep: its integral stays empty, so that
putting its T_i back does not release what the P loop's steady error had summed."""
REACH = 1.1
"""The sweep's K_cr is taken only this far past the highest gain flown, unless that gain's
oscillation already died out more slowly than `SweepPlan.stop_rate`."""
CALM = 3.0
"""[s] The sweep ends at the loop's own K_p, still proportional, this long before the rest of
its PID is put back: near K_cr the gusts keep it swinging, and the PID would brake that hard."""
HAND_BACK = 3.0
"""[s] After the experiment, the vehicle holds where it is while the learnt tilt fed forward
fades out over this long (the loop's own integral takes it over), watched as it was."""
DT_FIT = 0.02
"""[s] The sweep's record, resampled for its model's fit."""
TI_OFF = 1e4
"""[s] The integral time that leaves a PID proportional: its parameters' maximum."""


@dataclass(frozen=True)
class Experiment:
    """What both experiments share: the loop, the axis, the height, and the limits that
    abort them."""

    loop: str = "speed"
    axis: str = "x"
    height: float = 3.0
    max_tilt: float = math.radians(20.0)
    max_excursion: float = 4.0
    """[m] from where the experiment began."""

    def __post_init__(self) -> None:
        if self.loop not in PARAMS or self.axis not in ("x", "y"):
            raise ValueError("loop must be speed or position, axis x or y")


@dataclass(frozen=True)
class RelayPlan(Experiment):
    """The relay: how hard, how long."""

    amplitude: float = math.radians(5.0)
    """The relay's amplitude: tilt [rad] for the speed loop, speed [m/s] for the position."""
    hysteresis: float = 0.05
    """[m/s] or [m]: the relay switches only past this, so sensor noise does not chatter."""
    relay_time: float = 40.0

    def __post_init__(self) -> None:
        super().__post_init__()
        limit = math.radians(8.0) if self.loop == "speed" else 1.0
        if not 0 < self.amplitude <= limit:
            unit = f"{math.degrees(limit):g} deg" if self.loop == "speed" else f"{limit:g} m/s"
            raise ValueError(f"the relay's amplitude must be within 0 and {unit}")
        if not 15.0 <= self.relay_time <= 300.0:
            raise ValueError("the relay must run 15 to 300 s")

    @property
    def duration(self) -> float:
        """[s] The relay's."""
        return self.relay_time


@dataclass(frozen=True)
class SweepPlan(Experiment):
    """The gain sweep: the kick, the gains tried, and when to stop."""

    max_tilt: float = math.radians(25.0)
    """Near the ultimate gain the gusts swing both axes (the gains are theirs): more room."""
    kick: float = 0.3
    """[m/s] The kick to the speed setpoint."""
    start: float = 0.2
    """[rad/(m/s)] The first proportional gain."""
    factor: float = 1.2
    """Each gain is the last times this at most (`tuning.next_sweep_gain`)."""
    kicks: int = 4
    """Kicks at each gain, alternately up and down; their responses are averaged."""
    listen: float = 8.0
    """[s] Of free oscillation after each kick."""
    stop_rate: float = 0.15
    """[1/s] The sweep stops once the oscillation dies out more slowly than this, or grows;
    at the first gain that means `start` was too near the ultimate gain, and it gives up."""
    max_gain: float = 3.0
    max_gains: int = 12
    max_start: float = 1.0
    """The highest first gain accepted (the paper's K_cr is 0.4); at run time the first gain
    must also not exceed the loop's own K_p, which the vehicle flies with."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.loop != "speed":
            # its free oscillation (3-5 s, damped by the speed loop's integral) is too slow
            # to fit in wind: K_cr came out 0.65-1.44 on six seeds
            raise ValueError("the sweep tunes the speed loop: for the position, --method relay")
        if not 0 < self.kick <= 1.0:
            raise ValueError("the kick must be within 0 and 1 m/s")
        if not 0 < self.start <= self.max_start:
            raise ValueError(f"the sweep's first gain must be within 0 and {self.max_start:g}")
        if not 1.05 <= self.factor <= 2.0:
            raise ValueError("the sweep's factor must be 1.05 to 2")
        if not 1 <= self.kicks <= 10 or not 4.0 <= self.listen <= 30.0:
            raise ValueError("the sweep takes 1 to 10 kicks a gain and listens 4 to 30 s")

    @property
    def rung_time(self) -> float:
        """[s] Flown at each gain."""
        return self.kicks * (KICK_TIME + self.listen)

    @property
    def duration(self) -> float:
        """[s] The longest the sweep can fly: every gain tried."""
        return self.max_gains * (self.rung_time + 2.0)


def tune_plan(
    method: str | None,
    loop: str,
    axis: str = "x",
    kick: float | None = None,
    start: float | None = None,
    amplitude: float | None = None,
    duration: float | None = None,
) -> RelayPlan | SweepPlan:
    """The plan from the command line's choices: by default the sweep for the speed loop,
    the relay for the position (its amplitude in degrees of tilt for the speed loop);
    ValueError, one line, for a choice the method does not take or out of its range."""
    if (method or ("sweep" if loop == "speed" else "relay")) == "sweep":
        if amplitude is not None or duration is not None:
            raise ValueError("--amplitude and --duration are the relay's: add --method relay")
        return SweepPlan(
            loop,
            axis,
            kick=kick if kick is not None else 0.3,
            start=start if start is not None else 0.2,
        )
    if kick is not None or start is not None:
        raise ValueError("--kick and --start are the sweep's, which tunes the speed loop only")
    if amplitude is None:
        amplitude = 5.0 if loop == "speed" else 0.3
    return RelayPlan(
        loop,
        axis,
        amplitude=math.radians(amplitude) if loop == "speed" else amplitude,
        relay_time=duration if duration is not None else 40.0,
    )


def tune_mission(plan: RelayPlan | SweepPlan, seed: int) -> Mission:
    """The mission the experiment flies: a take-off to the plan's height and a hold as long
    as the experiment may be (the runner flies the experiment instead of the hold)."""
    what = "relay experiment" if isinstance(plan, RelayPlan) else "gain sweep"
    text = f"""
name = "tune_{plan.loop}"
description = "{what} on the {plan.loop} loop, axis {plan.axis}"
height = {plan.height}
[vehicle]
seed = {seed}
[safety]
geofence_radius = {plan.max_excursion + 6.0}
max_speed = 3.0
[[segment]]
type = "hover"
name = "{"relay" if isinstance(plan, RelayPlan) else "sweep"}"
duration = {plan.duration}
"""
    return parse_mission(text, f"<tune {plan.loop}>")


def tilt_along(tel: VehicleTelemetry, i: int) -> float:
    """The tilt [rad] along world axis i (small angles): the thrust's lean that way."""
    roll, pitch, yaw = tel.euler_enu
    c, s = math.cos(yaw), math.sin(yaw)
    return c * pitch + s * roll if i == 0 else s * pitch - c * roll


def held_tilt(tilts: list) -> np.ndarray:
    """The tilt that held the vehicle still, from the tilts sampled over `TRIM_TIME`: the mean
    of their second half (the first still settles from the switch into offboard)."""
    return np.nanmean(np.asarray(tilts, float)[len(tilts) // 2 :], axis=0)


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

    def setpoint(self, t: float) -> Setpoint:
        """The relay's command at t, the other axes held where the relay began; the first
        `TRIM_TIME` seconds hold still and learn the trim."""
        tel = self.runner.link.telemetry
        i = 0 if self.plan.axis == "x" else 1
        if self._start is None:
            self._start = t
        if t - self._start < TRIM_TIME:
            self._tilts.append(tilt_along(tel, i))
            return Setpoint(self.center.copy(), np.zeros(3), np.zeros(3), 0.0)
        if self._tilts and self.plan.loop == "speed":
            self.trim = float(held_tilt(self._tilts))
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


@dataclass
class Kicks:
    """The sweep's setpoints at one gain: `plan.kicks` kicks, alternately up and down, each
    followed by `plan.listen` s of the loop on its own; and what the loop did."""

    plan: SweepPlan
    runner: MissionRunner
    center: np.ndarray
    t0: float
    gain: float
    trim: tuple[float, float]
    """The tilts [rad] along x and y that held the vehicle before the sweep, fed forward to
    the speed loop: without its integral, it would drift downwind."""
    t: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    """The speed [m/s] along the axis."""
    kick: list[float] = field(default_factory=list)
    """[m/s] The kick in each setpoint."""

    def setpoint(self, t: float) -> Setpoint:
        """The kick (or nothing) at t; the output recorded."""
        tel = self.runner.link.telemetry
        i = 0 if self.plan.axis == "x" else 1
        n, phase = divmod(t - self.t0, KICK_TIME + self.plan.listen)
        kicking = phase < KICK_TIME and n < self.plan.kicks  # none after the last one's listen
        kick = self.plan.kick * (-1.0 if int(n) % 2 else 1.0) if kicking else 0.0
        speed = float(tel.vel_enu[i])
        pos, vel, acc = self.center.copy(), np.zeros(3), np.zeros(3)
        for j in (0, 1):  # both axes fly speeds: the gains are both axes' loop's
            pos[j] = math.nan
            vel[j] = (kick if j == i else 0.0) - SPRING * float(tel.pos_enu[j] - self.center[j])
            acc[j] = G * math.tan(self.trim[j])
        if t <= self.t0 + self.plan.rung_time:  # what follows is not flown at this gain
            self.t.append(t)
            self.y.append(speed)
            self.kick.append(kick)
        return Setpoint(pos, vel, acc, 0.0)

    def decay(self) -> Decay:
        """The free oscillation after the kicks, their responses averaged (the downward
        ones turned over) so that the gusts in them cancel."""
        t, y = np.asarray(self.t), np.asarray(self.y)
        grid = np.arange(0.0, self.plan.listen, 0.02)
        period = KICK_TIME + self.plan.listen
        runs = [
            (-1.0 if n % 2 else 1.0) * np.interp(self.t0 + n * period + KICK_TIME + grid, t, y)
            for n in range(self.plan.kicks)
        ]
        return free_oscillation(grid, np.mean(runs, axis=0), self.gain)


@dataclass(frozen=True)
class HandBack:
    """The setpoint once the experiment is over (the sweep's gains put back): a hold where the
    vehicle was then, at the experiment's height, with the learnt tilt fed forward fading out
    over `HAND_BACK` seconds while the speed loop's integral, empty after the experiment,
    takes it over."""

    pos: np.ndarray
    trim: tuple[float, float]
    t0: float

    def setpoint(self, t: float) -> Setpoint:
        """The hold at t."""
        fade = max(0.0, 1.0 - (t - self.t0) / HAND_BACK)
        acc = np.array([G * math.tan(self.trim[0]) * fade, G * math.tan(self.trim[1]) * fade, 0])
        return Setpoint(self.pos.copy(), np.zeros(3), acc, 0.0)


class ExperimentRunner(MissionRunner):
    """Flies the tune mission with an experiment in place of its hold, watching for
    divergence; then works out the gains and (`apply`) sets them by the parameter protocol,
    read back."""

    def __init__(
        self,
        mission: Mission,
        session: Session,
        progress: Progress,
        plan: RelayPlan | SweepPlan,
        rule: str = "zn",
        apply: bool = False,
    ) -> None:
        super().__init__(mission, session, progress)
        self.plan = plan
        self.rule = rule
        self.apply = apply
        self.found: TuneResult | None = None
        self.problem = ""
        self.applied: dict[str, float] = {}
        self.refused = ""
        """Why the gains found were not applied (`apply`), if they were not."""

    def _watch(self, center: np.ndarray, label: str, t0: float) -> None:
        """One step of flight time, after the checks: the mission's, the tilt, the
        distance from `center`."""
        tel = self.link.telemetry
        self.check_flight()
        tilt = math.acos(min(1.0, math.cos(tel.euler_enu[0]) * math.cos(tel.euler_enu[1])))
        if tilt > self.plan.max_tilt:
            raise Abort(f"diverging: tilt {math.degrees(tilt):.0f} deg")
        off = float(np.linalg.norm(tel.pos_enu[:2] - center[:2]))
        if off > self.plan.max_excursion:
            raise Abort(f"diverging: {off:.1f} m from where the {label} began")
        self.progress(Phase.FLYING, label, self.clock.now() - t0, self.plan.duration, off)
        self.driver.step()

    def _hold_here(self, center: np.ndarray, trim: tuple[float, float]) -> HandBack:
        """The experiment's end: a hold where the vehicle is (`HandBack`), not a step back to
        where the experiment began."""
        here = self.link.telemetry.pos_enu
        hand_back = HandBack(np.array([here[0], here[1], center[2]]), trim, self.clock.now())
        self.streamer.set_source(hand_back.setpoint)
        return hand_back

    def _watch_until(self, end: float, center: np.ndarray, label: str, t0: float) -> None:
        """Flight time watched (`_watch`) until `end`."""
        while self.clock.now() < end:
            self._watch(center, label, t0)

    def _settle(self, hand_back: HandBack, center: np.ndarray, label: str, t0: float) -> None:
        """The hold watched by the experiment's limits until the trim has faded out."""
        self._watch_until(hand_back.t0 + HAND_BACK + 1.0, center, label, t0)

    def _apply_gains(self) -> None:
        """The rule's gains set on the vehicle, each read back; none at or above the ultimate
        gain (a model fitted badly can ask for that), and none once the operator aborted."""
        if self.found is None or not self.apply:
            return
        self._check_abort()
        gains = self.found.gains[self.rule]
        if gains.kp >= self.found.oscillation.k_cr:
            self.refused = (
                f"not applied: {self.rule}'s K_p {gains.kp:.3g} is at or above the ultimate "
                f"gain {self.found.oscillation.k_cr:.3g}"
            )
            return
        for name, value in zip(PARAMS[self.plan.loop], (gains.kp, gains.ti, gains.td), strict=True):
            self.applied[name] = float(self.params.set(name, value))


class RelayRunner(ExperimentRunner):
    """The relay experiment; the gains are applied in the air, after it."""

    plan: RelayPlan
    relay: Relay | None = None

    def _fly_segments(self, player: TrajectoryPlayer) -> None:
        self._set_phase(Phase.FLYING)
        t0 = self.clock.now()
        relay = Relay(self.plan, self, player.reference(t0).pos.copy())
        self.relay = relay
        self.streamer.set_source(relay.setpoint)
        self._watch_until(t0 + self.plan.duration, relay.center, "relay", t0)
        trim = (relay.trim, 0.0) if self.plan.axis == "x" else (0.0, relay.trim)
        self._settle(self._hold_here(relay.center, trim), relay.center, "relay", t0)
        try:
            self.found = analyse_relay(relay)
        except ValueError as exc:
            self.problem = str(exc)
            return
        self._apply_gains()


class SweepRunner(ExperimentRunner):
    """The gain sweep. The loop's gains are put back before the landing, after the sweep or
    its abort, while the link allows; a gain not put back aborts the flight, and the runner
    tries again once it ends (the result's `params_kept` then names what the vehicle still
    has)."""

    plan: SweepPlan

    def __init__(
        self,
        mission: Mission,
        session: Session,
        progress: Progress,
        plan: SweepPlan,
        rule: str = "zn",
        apply: bool = False,
    ) -> None:
        super().__init__(mission, session, progress, plan, rule, apply)
        self.decays: list[Decay] = []
        self.kicks: list[Kicks] = []
        kp, ti, td = PARAMS[plan.loop]
        self.swept = (kp, ti, td, INTEGRAL_LIMIT)
        """The parameters the sweep changes, in the order they go back: the integral limit
        last, so that the integral starts empty under the loop's own T_i."""
        self.own: dict[str, float] = {}
        """Their values before the sweep."""

    def _preflight(self) -> None:
        super()._preflight()
        self.own = {name: float(self.params.get(name)) for name in self.swept}
        kp = self.swept[0]
        if self.plan.start > self.own[kp]:
            raise Abort(
                f"the sweep's first gain, {self.plan.start:g}, is above the loop's own {kp} "
                f"({self.own[kp]:g}): start lower (--start)"
            )

    def _fly_segments(self, player: TrajectoryPlayer) -> None:
        self._set_phase(Phase.FLYING)
        t0 = self.clock.now()
        center = player.reference(t0).pos.copy()
        tilts = []
        while self.clock.now() < t0 + TRIM_TIME:  # the loop's own gains hold it still
            self._watch(center, "sweep", t0)
            tilts.append([tilt_along(self.link.telemetry, j) for j in (0, 1)])
        held = held_tilt(tilts)
        trim = (float(held[0]), float(held[1]))
        for name in self.swept:  # the runner's backstop (a mission's value stays the one)
            self._previous.setdefault(name, self.own[name])
        try:
            swept = self._sweep(center, trim, t0)
            self.params.set(self.swept[0], self.own[self.swept[0]])
            # the ringing near K_cr dies out under P alone
            self._watch_until(self.clock.now() + CALM, center, "sweep", t0)
        finally:
            hand_back = self._hold_here(center, trim)  # no kick while the gains go back
            self._put_back()
        kept = [name for name in self.swept if name in self._previous]
        if kept:
            raise Abort(f"not put back: {', '.join(kept)} (the sweep's values)")
        self._settle(hand_back, center, "sweep", t0)
        if not swept:
            return
        try:
            self.found = analyse_sweep(self)
        except ValueError as exc:
            self.problem = str(exc)
            return
        self.problem = ""
        self._apply_gains()

    def _sweep(self, center: np.ndarray, trim: tuple[float, float], t0: float) -> bool:
        """The P loop kicked at rising gains until its oscillation barely dies out; False
        when there is nothing to analyse (`problem` says why)."""
        plan = self.plan
        kp, ti, td, limit = self.swept
        self.params.set(limit, 0.0)
        self.params.set(ti, TI_OFF)
        self.params.set(td, 0.0)
        gain = plan.start
        for _ in range(plan.max_gains):
            self.params.set(kp, gain)
            kicks = Kicks(plan, self, center, self.clock.now(), gain, trim)
            self.kicks.append(kicks)
            self.streamer.set_source(kicks.setpoint)
            while self.clock.now() < kicks.t0 + plan.rung_time:
                self._watch(center, "sweep", t0)
                speed = float(np.max(np.abs(self.link.telemetry.vel_enu[:2])))
                if speed > SWING * plan.kick:
                    raise Abort(f"diverging: {speed:.2f} m/s at gain {gain:g}")
            try:
                self.decays.append(kicks.decay())
            except ValueError as exc:
                self.problem = str(exc)
                if self.decays:
                    return True
                last, gain = gain, gain * plan.factor  # too damped to see yet: go on up
            else:
                rate = self.decays[-1].rate
                if len(self.decays) == 1 and rate > -plan.stop_rate:
                    how = "grows" if rate >= 0 else f"dies out at only {-rate:.2f} 1/s"
                    self.problem = (
                        f"at gain {gain:g}, the first whose oscillation was seen, it already "
                        f"{how}: start lower (--start)"
                    )
                    return False
                last, gain = gain, next_sweep_gain(self.decays, plan.factor)
                if rate > -plan.stop_rate or gain < 1.02 * last:
                    return True
            if gain > plan.max_gain:
                seen = "dies out" if self.decays else "is not seen"
                self.problem = f"the oscillation still {seen} at gain {last:g}"
                return True
        return True

    def _put_back(self) -> None:
        """The loop's own gains again, in `swept`'s order, before the vehicle lands. What the
        link loses or the vehicle refuses stays with the runner, which tries again once the
        flight ends; the integral limit stays 0 unless K_p and T_i went back."""
        for name in self.swept:
            if name not in self._previous or self.link.state == LinkState.LOST:
                continue
            if name == INTEGRAL_LIMIT and any(n in self._previous for n in self.swept[:2]):
                continue  # under the sweep's T_i its limit would be no limit
            try:
                self.params.set(name, self._previous[name])
            except (LinkLost, CommandError) as exc:
                log.error("%s not put back to %g: %s", name, self._previous[name], exc)
                continue
            del self._previous[name]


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
    if found.decays:
        lines = [
            f"sweep: K_cr {o.k_cr:.3f}, T_cr {o.t_cr:.2f} s (from {o.periods} gains)",
            "  gain " + " ".join(f"{d.gain:>6.3f}" for d in found.decays),
            "  decay" + " ".join(f"{-d.rate:>6.3f}" for d in found.decays) + "  [1/s]",
            "  T    " + " ".join(f"{d.period:>6.2f}" for d in found.decays) + "  [s]",
        ]
    else:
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
