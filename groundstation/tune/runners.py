"""`groundstation tune`'s experiments flown: mission runners that fly the experiment in place
of the tune mission's hold, watch it for divergence (a tilt, a swing, an excursion beyond the
plan's limits: hold, then land, as Ctrl-C does) on top of every mission's checks, work out the
gains (`results`, also kept in the flight's summary) and, asked to, set them by the
parameter protocol once the vehicle has landed, read back. None starts while the speed loop
has a sweep's gains.

The sweep's gains go back before the vehicle lands, however the flight ends while the link
holds: K_p first, after a calm under P alone, the integral limit last; a gain not put back
aborts the flight, and the runner tries again once it ends (`tune` then names what the vehicle
still has).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.result import FlightResult, Outcome
from groundstation.flight.session import Session
from groundstation.link.vehicle_link import CommandError, LinkLost, LinkState
from groundstation.mission.runner import Abort, MissionRunner, Phase, Progress
from groundstation.mission.schema import Mission
from groundstation.mission.swept_gains import SWEPT_TI, refuse_swept_gains
from groundstation.tune.plans import PARAMS, RelayPlan, SweepPlan
from groundstation.tune.results import TuneResult, analyse_relay, analyse_sweep, as_json
from groundstation.tune.rules import Decay, next_sweep_gain
from groundstation.tune.sources import (
    HAND_BACK,
    TRIM_TIME,
    WIND_DOWN,
    HandBack,
    Kicks,
    Relay,
    held_tilt,
    tilt_along,
)

__all__ = ["INTEGRAL_LIMIT", "ExperimentRunner", "RelayRunner", "SweepRunner"]

log = logging.getLogger("groundstation.tune")

SWING = 4.0
"""The sweep aborts once the vehicle's speed, on either axis, is this many kicks: the gain
is past critical."""
INTEGRAL_LIMIT = "HB_VEL_IMAX"
"""The speed PID's integral limit, 0 during the sweep: its integral stays empty, so that
putting its T_i back does not release what the P loop's steady error had summed."""
CALM = 3.0
"""[s] The sweep ends at the loop's own K_p, still proportional, this long before the rest of
its PID is put back: near K_cr the gusts keep it swinging, and the PID would brake that hard."""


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

    def _preflight(self) -> None:
        super()._preflight()
        refuse_swept_gains(self.params)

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

    def run(self) -> FlightResult:
        """The flight, then (`apply`) the gains found set on the landed vehicle: set in the
        air they would last for that flight only (`autopilot.flight_gains`)."""
        result = super().run()
        if result.outcome == Outcome.COMPLETED and not self.link.telemetry.armed:
            try:
                self._apply_gains()
            except (Abort, CommandError, LinkLost) as exc:
                self.refused = f"not applied: {exc}"
        if self.found is not None:
            result.experiment = as_json(self.found, self.rule, self.plan.loop, self.applied)
        return result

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
    """The relay experiment."""

    plan: RelayPlan
    relay: Relay | None = None

    def _fly_segments(self, player: TrajectoryPlayer) -> None:
        self._set_phase(Phase.FLYING)
        t0 = self.clock.now()
        relay = Relay(self.plan, self, player.reference(t0).pos.copy())
        self.relay = relay
        self.streamer.set_source(relay.setpoint)
        self._watch_until(t0 + self.plan.duration, relay.center, "relay", t0)
        relay.winding_down = self.clock.now()
        self._watch_until(relay.winding_down + WIND_DOWN, relay.center, "relay", t0)
        trim = (relay.trim, 0.0) if self.plan.axis == "x" else (0.0, relay.trim)
        self._settle(self._hold_here(relay.center, trim), relay.center, "relay", t0)
        try:
            self.found = analyse_relay(relay)
        except ValueError as exc:
            self.problem = str(exc)
        self._check_abort()  # the operator's word while the gains were worked out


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
        self._check_abort()  # the operator's word while the gains were worked out

    def _sweep(self, center: np.ndarray, trim: tuple[float, float], t0: float) -> bool:
        """The P loop kicked at rising gains until its oscillation barely dies out; False
        when there is nothing to analyse (`problem` says why)."""
        plan = self.plan
        kp, ti, td, limit = self.swept
        self.params.set(limit, 0.0)
        self.params.set(ti, SWEPT_TI)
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
