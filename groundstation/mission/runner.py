"""Flying a mission: pre-flight checks, arming, take-off, the segments in offboard, landing,
and the checks; the state machine every scripted flight (and the UI's mission panel) uses.

Phases, in order: PREFLIGHT (link, GPS fix, battery, home, the vehicle's own pre-arm
checks), TAKEOFF (arm, AUTO.TAKEOFF to the mission height), OFFBOARD (stream the path's start
point, then switch mode, the PX4 way: setpoints first), FLYING (the segments, watched every
tick for the geofence, the speed limit, the link and the mode), LANDING (hold, AUTO.LAND,
wait for the disarm), DONE. An abort (the operator, a safety limit, the vehicle leaving
offboard) goes to ABORTING: hold for `abort_hold` seconds, then land. A lost link ends the
flight where it stands: the vehicle's own failsafe (offboard loss: hold, then land) is all
that is left.

The runner is the flight core composed for a mission (`groundstation.flight`): the
session's streamer plays the mission's path (`TrajectoryPlayer`), a `TimeDriver` lets its
ticks pass (in real time it sleeps while the streamer's thread sends; in lockstep each tick
sends the tick's setpoints and grants the vehicle the tick), offboard is entered the PX4
way (`enter_offboard`) and the mission's `Geofence` is watched.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from enum import Enum

import numpy as np

from common.mavlink.dialect import LandedState, mavlink
from common.mavlink.px4 import Px4Mode
from groundstation.flight.driver import TimeDriver
from groundstation.flight.offboard import LEAD_IN, enter_offboard, mode_to_arm
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.result import FlightResult, Outcome
from groundstation.flight.session import Session
from groundstation.flight.watch import Concern, FlightWatch
from groundstation.link.telemetry import Position
from groundstation.link.vehicle_link import CommandError, LinkLost, LinkState
from groundstation.mission.checks import evaluate
from groundstation.mission.schema import Mission
from groundstation.mission.swept_gains import refuse_swept_gains

__all__ = ["MissionRunner", "Phase", "takeoff_timeout"]

log = logging.getLogger("hummingbird.mission")
M = mavlink
TICK = 0.1
"""[s] The runner's step in real time: safety is checked and progress reported this often."""
LOCKSTEP_TICK = 0.2
"""[s] The step in lockstep: the vehicle is granted this much time at once, with the
setpoints for it stamped ahead (a round trip per grant is the cost of fast mode)."""
PREFLIGHT_TIMEOUT = 30.0
TAKEOFF_TOLERANCE = 0.3
"""[m] The take-off is done once the vehicle holds (AUTO.LOITER) this close to the height."""
TELEMETRY = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE)
"""Streamed at the mission's telemetry rate (the paper logged at 50 Hz)."""
STATUS = (
    (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0),
    (M.MAVLINK_MSG_ID_SYS_STATUS, 2.0),
    (M.MAVLINK_MSG_ID_HOME_POSITION, 1.0),
    (M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 10.0),
)
GROUND_TRUTH = M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
"""The simulator's true state, asked for at the telemetry rate, last, so that the log has it
beside the estimate (`groundstation report`); a vehicle without one (the bridge, a real PX4)
refuses or ignores the request, and the flight goes on without it."""


def takeoff_timeout(height: float) -> float:
    """[s] How long a take-off to `height` [m] may take before the flight fails: a climb at
    half a metre a second, and a margin."""
    return height / 0.5 + 15.0


class Phase(Enum):
    """Where the flight is."""

    PREFLIGHT = "pre-flight"
    TAKEOFF = "take-off"
    OFFBOARD = "entering offboard"
    FLYING = "flying"
    LANDING = "landing"
    ABORTING = "aborting"
    DONE = "done"


Progress = Callable[[Phase, str, float, float, float], None]
"""progress(phase, segment name, time into the path, path duration, tracking error now)."""


class Abort(Exception):
    """Stop the segments and land."""


class LetGo(Exception):
    """The vehicle disarmed in flight: its motors stopped, or it handed itself to the R/C
    pilot (the bridge does when its loop stalls). No hold, no landing: it is not ours any
    more (only the mission's parameters are put back)."""


class MissionRunner:
    """Flies one mission in a session (its link, clock and streamer)."""

    def __init__(
        self, mission: Mission, session: Session, progress: Progress | None = None
    ) -> None:
        self.mission = mission
        self.link = session.link
        self.clock = session.clock
        self.streamer = session.streamer
        self.params = session.params
        self.driver = TimeDriver(
            self.clock, self.streamer, LOCKSTEP_TICK if self.clock.lockstep else TICK
        )
        self.progress = progress or (lambda *a: None)
        self.fence = mission.safety.fence
        self.phase = Phase.PREFLIGHT
        self.player: TrajectoryPlayer | None = None
        self.watch = FlightWatch(self.fence, mission.safety.max_speed, np.zeros(3))
        """The watch of the segments, from where the vehicle armed (made as they start)."""
        self._abort_reason: str | None = None
        self._samples: list[Position] = []
        self._samples_lock = threading.Lock()
        self._home = np.zeros(3)
        self._kills = session.link.kills
        """Kills sent before this flight: one sent during it leaves nothing to land."""
        self._previous: dict[str, float | int] = {}
        """The vehicle's own values of the parameters the mission set, to put back."""

    # -- control ------------------------------------------------------------------------

    def abort(self, reason: str = "aborted by the operator") -> None:
        """Ask for an abort (thread-safe; e.g. from Ctrl-C): hold, then land."""
        if self._abort_reason is None:
            self._abort_reason = reason

    def _on_item(self, item: object) -> None:
        if isinstance(item, Position):
            with self._samples_lock:
                self._samples.append(item)

    def _set_phase(self, phase: Phase) -> None:
        if phase != self.phase:
            self.phase = phase
            log.info("phase: %s", phase.value)
            self.progress(phase, "", 0.0, self.mission.duration, math.nan)

    def _check_abort(self) -> None:
        if self._abort_reason:
            raise Abort(self._abort_reason)

    # -- time ---------------------------------------------------------------------------

    def _wait(
        self, condition: Callable[[], bool], timeout: float, what: str, abortable: bool = False
    ) -> None:
        end = self.clock.now() + timeout
        while not condition():
            if abortable:
                self._check_abort()
            if self.link.state == LinkState.LOST:
                raise LinkLost(f"link lost while waiting for {what}")
            if self.clock.now() >= end:
                raise TimeoutError(f"no {what} within {timeout:g} s")
            self.driver.step()

    # -- the flight ---------------------------------------------------------------------

    def run(self) -> FlightResult:
        """Fly the mission; never raises for flight problems (they are the result)."""
        result = FlightResult()
        t_start = self.clock.now()
        self.streamer.set_rate(self.mission.link.setpoint_rate)
        self.streamer.reset_stats()
        self.link.add_listener(self._on_item)
        try:
            self._preflight()
            self._takeoff()
            self._fly_segments(self._enter_offboard())
            self._land(Phase.LANDING)
            result.outcome = Outcome.COMPLETED
        except Abort as exc:
            result.outcome, result.reason = Outcome.ABORTED, str(exc)
            log.warning("abort: %s", exc)
            if self.phase != Phase.PREFLIGHT:  # before arming there is nothing to land
                self._abort_landing(result)
        except LetGo as exc:
            result.outcome, result.reason = Outcome.FAILED, str(exc)
            log.error("flight failed: %s", exc)
        except (LinkLost, TimeoutError, CommandError) as exc:
            result.outcome, result.reason = Outcome.FAILED, str(exc)
            log.error("flight failed: %s", exc)
            self.streamer.set_source(None)
            # a take-off that failed (no height in time, its ACK lost) may have left the
            # vehicle climbing or hovering: it is landed as an abort would
            airborne = self.phase in (Phase.OFFBOARD, Phase.FLYING) or (
                self.phase == Phase.TAKEOFF and self.link.telemetry.armed
            )
            if airborne and self.link.state != LinkState.LOST:
                self._abort_landing(result)
        finally:
            self.streamer.set_source(None)
            self.link.remove_listener(self._on_item)
            self._restore_params(result)
        self._set_phase(Phase.DONE)
        result.flight_time = self.clock.now() - t_start
        result.stream = self.streamer.stats()
        self._collect(result)
        return result

    def _preflight(self) -> None:
        self.progress(Phase.PREFLIGHT, "", 0.0, self.mission.duration, math.nan)
        link, tel = self.link, self.link.telemetry
        rates = TELEMETRY + (
            (M.MAVLINK_MSG_ID_ATTITUDE_TARGET,) if self.mission.link.rate_setpoints else ()
        )
        for msg_id in rates:
            link.set_rate(msg_id, self.mission.link.telemetry_rate)
        for msg_id, hz in STATUS:
            link.set_rate(msg_id, hz)
        try:
            link.set_rate(GROUND_TRUTH, self.mission.link.telemetry_rate)
        except CommandError as exc:
            if exc.result is None:
                raise  # unanswered: the link is in trouble, as for any other rate
            log.info("no ground truth in this flight's log: %s", exc)
        link.request(M.MAVLINK_MSG_ID_HOME_POSITION)
        if tel.armed:
            raise CommandError(
                "pre-flight",
                M.MAV_RESULT_DENIED,
                "the vehicle is armed already: land and disarm it first",
            )

        def ready() -> bool:
            return (
                tel.gps_fix >= 3
                and tel.prearm_ok
                and tel.home_enu is not None
                and tel.battery_remaining >= self.mission.safety.min_battery
            )

        try:
            self._wait(ready, PREFLIGHT_TIMEOUT, "pre-flight readiness", abortable=True)
        except TimeoutError:
            problems = [
                p
                for p, bad in (
                    (f"GPS fix {tel.gps_fix} (need 3D)", tel.gps_fix < 3),
                    ("the vehicle's pre-arm checks fail", not tel.prearm_ok),
                    ("no home position", tel.home_enu is None),
                    (
                        f"battery {tel.battery_remaining:.0%} (need "
                        f"{self.mission.safety.min_battery:.0%})",
                        not tel.battery_remaining >= self.mission.safety.min_battery,
                    ),
                )
                if bad
            ]
            raise TimeoutError("pre-flight checks failed: " + "; ".join(problems)) from None
        self._set_params()
        self.params.set("MIS_TAKEOFF_ALT", float(self.mission.height))

    def _set_params(self) -> None:
        """The mission's [params], each read first (its type, and the value to put back),
        then set and read back; a name the vehicle lacks or a value it refuses stops the
        flight before take-off, as does a speed loop left with a sweep's gains (for the
        Hummingbird's own parameters, HB_)."""
        if any(name.startswith("HB_") for name in self.mission.params):
            refuse_swept_gains(self.params)
        for name, value in self.mission.params.items():
            old, typed = self.params.read_for_set(name, value)
            self._previous[name] = old  # before the set: its echo may be lost once it is taken
            self.params.set(name, typed, isinstance(typed, int))
            log.info("parameter %s: %g -> %g for this flight", name, old, value)

    def _restore_params(self, result: FlightResult) -> None:
        """Put back what the mission's [params] changed; what could not be (a lost link, a
        refusal) is named in the result: the vehicle keeps the mission's value. Once a set
        goes unanswered, the rest are not tried (the uplink is gone: each would wait as long)."""
        answered = True
        for name, old in self._previous.items():
            try:
                if self.link.state == LinkState.LOST or not answered:
                    raise LinkLost("link lost" if answered else "an earlier set went unanswered")
                self.params.set(name, old, isinstance(old, int))
            except (LinkLost, CommandError) as exc:
                log.warning("parameter %s not restored to %g: %s", name, old, exc)
                result.params_kept.append(name)
                answered = answered and not (isinstance(exc, CommandError) and exc.result is None)
        result.params_set = {
            n: self.mission.params[n] for n in self._previous if n in self.mission.params
        }
        self._previous = {}

    def _takeoff(self) -> None:
        tel = self.link.telemetry
        self._check_abort()  # an abort during the pre-flight: the motors never start
        self._set_phase(Phase.TAKEOFF)
        mode_to_arm(self.link)
        try:  # an abort (or a kill) while the arm is under way stops it: the motors never start
            self.link.arm(kills=self._kills, stop=lambda: self._abort_reason or "")
        except CommandError:
            self._check_abort()
            raise
        if tel.armed_at_enu is None:
            raise CommandError("take-off", None, "the vehicle reports no position")
        self._home = tel.armed_at_enu.copy()
        self._check_abort()  # (armed on the ground: the abort lands, and so disarms)
        self.link.takeoff()
        self._wait(
            lambda: (
                tel.mode == Px4Mode.LOITER
                and tel.landed != LandedState.ON_GROUND
                and abs(tel.pos_enu[2] - self._home[2] - self.mission.height) < TAKEOFF_TOLERANCE
            ),
            takeoff_timeout(self.mission.height),
            "take-off to the mission height",
            abortable=True,
        )

    def _enter_offboard(self) -> TrajectoryPlayer:
        self._set_phase(Phase.OFFBOARD)
        tel = self.link.telemetry
        # the path is relative to home (where the vehicle armed), and begins after a lead-in
        player = TrajectoryPlayer(
            self.mission.path, self._home, self.clock.now() + LEAD_IN, self.mission.name
        )
        self.player = player
        self.watch = FlightWatch(self.fence, self.mission.safety.max_speed, self._home)
        enter_offboard(self.link, self.streamer, player.reference, self.driver.pass_time)
        self._wait(lambda: tel.mode == Px4Mode.OFFBOARD, 3.0, "OFFBOARD in the heartbeat")
        return player

    def check_flight(self) -> None:
        """Between two steps in offboard: abort (hold, then land) on the operator's word, or
        on the flight watch's concern (the vehicle left offboard, the geofence, the speed
        limit); a lost link, or a vehicle that disarmed (or let go to its R/C pilot), fails."""
        self._check_abort()
        verdict = self.watch.check(self.link.telemetry, self.link.state)
        if verdict is None:
            return
        if verdict.concern == Concern.LINK_LOST:
            raise LinkLost("link lost during the segments")
        if verdict.concern == Concern.DISARMED:
            raise LetGo(verdict.reason)
        raise Abort(verdict.reason)

    def _fly_segments(self, player: TrajectoryPlayer) -> None:
        self._set_phase(Phase.FLYING)
        tel = self.link.telemetry
        end = player.t0 + self.mission.duration
        while self.clock.now() < end:
            self.check_flight()
            t_path = player.path_time(self.clock.now())
            i = self.mission.path.segment_at(max(0.0, t_path))
            ref = player.reference(self.clock.now())
            err = float(np.linalg.norm(tel.pos_enu[:2] - ref.pos[:2]))
            self.progress(
                Phase.FLYING, self.mission.segments[i].name, t_path, self.mission.duration, err
            )
            self.driver.step()

    def _land(self, phase: Phase) -> None:
        self._set_phase(phase)
        tel = self.link.telemetry
        try:
            self.link.set_mode(Px4Mode.LOITER)  # leave offboard before the stream stops
        finally:
            self.streamer.set_source(None)
        self.link.land()
        self._wait(
            lambda: tel.landed == LandedState.ON_GROUND and not tel.armed,
            self.mission.height / 0.3 + 20.0,
            "landing and disarm",
        )

    def _abort_landing(self, result: FlightResult) -> None:
        """Hold `abort_hold` seconds, then land; a failure here is added to the reason. A
        vehicle landing or returning of its own accord (its failsafe: offboard lost, the
        battery, the geofence) is not interrupted: its landing is waited for."""
        self._set_phase(Phase.ABORTING)
        tel = self.link.telemetry
        if not tel.armed or self.link.kills != self._kills:  # killed (the heartbeat may lag),
            return  # or never armed: nothing to land (a LAND would only be left as its mode)
        try:
            if tel.mode in (Px4Mode.LAND, Px4Mode.RTL):
                self.streamer.set_source(None)
                self._set_phase(Phase.LANDING)
                self._wait(
                    lambda: tel.landed == LandedState.ON_GROUND and not tel.armed,
                    self.mission.height / 0.3 + 20.0 + self.mission.safety.geofence_radius,
                    f"the vehicle's own landing ({tel.mode.label})",
                )
                return
            self.link.set_mode(Px4Mode.LOITER)
            self.streamer.set_source(None)
            hold_until = self.clock.now() + self.mission.safety.abort_hold
            self._wait(
                lambda: self.clock.now() >= hold_until,
                self.mission.safety.abort_hold + 1.0,
                "the abort hold",
            )
            self._land(Phase.LANDING)
        except (LinkLost, TimeoutError, CommandError) as exc:
            result.reason += f"; then {exc}"
            if result.outcome == Outcome.ABORTED:
                result.outcome = Outcome.FAILED

    def _collect(self, result: FlightResult) -> None:
        with self._samples_lock:
            samples = list(self._samples)
        if not samples or self.player is None:
            return
        result.path_start_unix = self.clock.unix(self.player.t0)
        result.home_enu = (float(self._home[0]), float(self._home[1]), float(self._home[2]))
        t = np.array([s.time for s in samples]) - self.player.t0
        pos = np.array([s.pos for s in samples]) - self._home
        keep = (t >= -LEAD_IN) & (t <= self.mission.duration + 1.0)
        result.times, result.positions = t[keep], pos[keep]
        result.references = (
            np.array([self.mission.path.sample(x).pos for x in result.times])
            if keep.any()
            else np.zeros((0, 3))
        )
        if result.outcome == Outcome.COMPLETED:
            result.checks = evaluate(
                result.times,
                result.positions,
                self.mission.path,
                [(s.name, s.checks) for s in self.mission.segments],
                result.references,  # the path sampled once
            )
