"""The setpoints of `groundstation tune`'s experiments, as the streamer's sources: the relay
(each setpoint from the latest telemetry), the sweep's kicks at one gain, and the hold that
hands the loop back once the experiment is over; and the tilt that held the vehicle still
against the wind, fed forward to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from groundstation.link.telemetry import VehicleTelemetry
from groundstation.mission.runner import MissionRunner
from groundstation.trajectories import Setpoint
from groundstation.tune.plans import KICK_TIME, RelayPlan, SweepPlan
from groundstation.tune.rules import Decay, free_oscillation

__all__ = ["HAND_BACK", "TRIM_TIME", "HandBack", "Kicks", "Relay", "held_tilt", "tilt_along"]

G = 9.81
"""[m/s^2] For the tilt a horizontal acceleration needs."""
TRIM_TIME = 3.0
"""[s] The experiment first holds still this long, learning from its second half the tilt
that holds the vehicle against the wind (`held_tilt`)."""
DRIFT_GAIN = math.radians(1.0)
"""[rad/m] The speed relay's bias per metre of drift: a spring with a period near 15 s, far
below the oscillation's frequency, so gusts do not carry the vehicle away."""
SPRING = 0.1
"""[1/s] The speed sweep's pull back to where it began, per metre: slow beside the
oscillation (2.5 rad/s), so it holds the vehicle against the wind without shaping the loop."""
WIND_DOWN = 4.0
"""[s] After the relay, its amplitude shrinks to nothing over this long (not recorded), and
its oscillation with it: handed back mid-swing, the loops would take over a vehicle already
moving and an estimate late behind it."""
HAND_BACK = 3.0
"""[s] After the experiment, the vehicle holds where it is while the learnt tilt fed forward
fades out over this long (the loop's own integral takes it over), watched as it was."""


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
    winding_down: float | None = None
    """When the relay began to wind down (`WIND_DOWN`)."""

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
        recorded = self.winding_down is None
        if self.winding_down is not None:
            d *= max(0.0, 1.0 - (t - self.winding_down) / WIND_DOWN)
        if not self._out:
            self._out = -d if y > 0 else d
        elif y > eps:
            self._out = -d
        elif y < -eps:
            self._out = d
        else:
            self._out = math.copysign(d, self._out)
        if recorded:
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
