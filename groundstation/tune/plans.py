"""What `groundstation tune` flies: the plan of its experiment (the gain sweep or the relay,
their sizes and the limits that abort them) and the mission that carries it (a take-off and a
hold as long as the experiment may be: the runner flies the experiment in place of the hold).

The sweep (the paper's, for the speed loop) runs the speed loop as a proportional controller
alone and kicks it at rising gains; the relay closes the loop on the ground station through a
relay, for the speed or the position loop (`runners`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.mission.schema import Mission, parse_mission

__all__ = [
    "KICK_TIME",
    "PARAMS",
    "Experiment",
    "RelayPlan",
    "SweepPlan",
    "tune_mission",
    "tune_plan",
]

PARAMS = {
    "speed": ("HB_VEL_P", "HB_VEL_TI", "HB_VEL_TD"),
    "position": ("HB_POS_P", "HB_POS_TI", "HB_POS_TD"),
}
"""The vehicle's parameters of each loop's PID (K_p, T_i, T_d)."""

KICK_TIME = 1.0
"""[s] How long each of the sweep's kicks holds the setpoint off."""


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
