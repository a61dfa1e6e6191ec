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

The runner advances in ticks of `TICK` seconds of its clock: in real time it sleeps while
the streamer's thread sends; in lockstep each tick sends the tick's setpoints and grants the
vehicle the tick (`SetpointStreamer.advance`).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode
from groundstation.link import CommandError, LinkLost, LinkState, VehicleLink
from groundstation.mission.checks import CheckResult, evaluate
from groundstation.mission.schema import Mission
from groundstation.streamer import SetpointStreamer, StreamStats
from groundstation.telemetry import Position
from groundstation.trajectories import Setpoint

__all__ = ["FlightResult", "MissionRunner", "Outcome", "Phase"]

log = logging.getLogger("hummingbird.mission")
M = mavlink
TICK = 0.1
"""[s] The runner's step in real time: safety is checked and progress reported this often."""
LOCKSTEP_TICK = 0.2
"""[s] The step in lockstep: the vehicle is granted this much time at once, with the
setpoints for it stamped ahead (a round trip per grant is the cost of fast mode)."""
LEAD_IN = 1.0
"""[s] Setpoints at the path's start streamed before the path begins (offboard entry)."""
PREFLIGHT_TIMEOUT = 30.0
TELEMETRY = (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE)
"""Streamed at the mission's telemetry rate (the paper logged at 50 Hz)."""
STATUS = (
    (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 5.0),
    (M.MAVLINK_MSG_ID_SYS_STATUS, 2.0),
    (M.MAVLINK_MSG_ID_HOME_POSITION, 1.0),
    (M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 10.0),
)


class Phase(Enum):
    """Where the flight is."""

    PREFLIGHT = "pre-flight"
    TAKEOFF = "take-off"
    OFFBOARD = "entering offboard"
    FLYING = "flying"
    LANDING = "landing"
    ABORTING = "aborting"
    DONE = "done"


class Outcome(Enum):
    """How a flight ended."""

    COMPLETED = "completed"  # flown and landed; the checks say if it passed
    ABORTED = "aborted"  # stopped early (operator or a safety limit), landed
    FAILED = "failed"  # link or vehicle failure


@dataclass
class FlightResult:
    """What a flight did."""

    outcome: Outcome = Outcome.FAILED
    reason: str = ""
    checks: list[CheckResult] = field(default_factory=list)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s from the path's start
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    references: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    stream: StreamStats | None = None
    flight_time: float = 0.0

    @property
    def passed(self) -> bool:
        """Completed, and every check within its limit."""
        return self.outcome == Outcome.COMPLETED and all(c.passed for c in self.checks)


Progress = Callable[[Phase, str, float, float, float], None]
"""progress(phase, segment name, time into the path, path duration, tracking error now)."""


class Abort(Exception):
    """Stop the segments and land."""


class MissionRunner:
    """Flies one mission over a link, on a clock."""

    def __init__(
        self, mission: Mission, link: VehicleLink, clock: object, progress: Progress | None = None
    ) -> None:
        self.mission = mission
        self.link = link
        self.clock = clock
        self.progress = progress or (lambda *a: None)
        self.streamer = SetpointStreamer(link, clock, mission.link.setpoint_rate)
        self.phase = Phase.PREFLIGHT
        self._abort_reason: str | None = None
        self._samples: list[Position] = []
        self._samples_lock = threading.Lock()
        self._path_t0 = math.nan
        self._home = np.zeros(3)
        link.add_listener(self._on_item)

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

    # -- time ---------------------------------------------------------------------------

    def _tick(self) -> None:
        if self.clock.lockstep:
            self.streamer.advance(self.clock.now() + LOCKSTEP_TICK)
        else:
            self.clock.sleep_until(self.clock.now() + TICK)

    def _wait(
        self, condition: Callable[[], bool], timeout: float, what: str, abortable: bool = False
    ) -> None:
        end = self.clock.now() + timeout
        while not condition():
            if abortable and self._abort_reason:
                raise Abort(self._abort_reason)
            if self.link.state == LinkState.LOST:
                raise LinkLost(f"link lost while waiting for {what}")
            if self.clock.now() >= end:
                raise TimeoutError(f"no {what} within {timeout:g} s")
            self._tick()

    # -- the flight ---------------------------------------------------------------------

    def run(self) -> FlightResult:
        """Fly the mission; never raises for flight problems (they are the result)."""
        result = FlightResult()
        t_start = self.clock.now()
        try:
            self._preflight()
            self._takeoff()
            self._enter_offboard()
            self._fly_segments()
            self._land(Phase.LANDING)
            result.outcome = Outcome.COMPLETED
        except Abort as exc:
            result.outcome, result.reason = Outcome.ABORTED, str(exc)
            log.warning("abort: %s", exc)
            self._abort_landing(result)
        except (LinkLost, TimeoutError, CommandError) as exc:
            result.outcome, result.reason = Outcome.FAILED, str(exc)
            log.error("flight failed: %s", exc)
            self.streamer.set_source(None)
            if self.phase in (Phase.OFFBOARD, Phase.FLYING) and self.link.state != LinkState.LOST:
                self._abort_landing(result)
        finally:
            self.streamer.stop()
        self._set_phase(Phase.DONE)
        result.flight_time = self.clock.now() - t_start
        result.stream = self.streamer.stats()
        self._collect(result)
        return result

    def _preflight(self) -> None:
        self.progress(Phase.PREFLIGHT, "", 0.0, self.mission.duration, math.nan)
        link, tel = self.link, self.link.telemetry
        for msg_id in TELEMETRY:
            link.set_rate(msg_id, self.mission.link.telemetry_rate)
        for msg_id, hz in STATUS:
            link.set_rate(msg_id, hz)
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
            self._wait(ready, PREFLIGHT_TIMEOUT, "pre-flight readiness")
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
        link.set_param("MIS_TAKEOFF_ALT", float(self.mission.height))

    def _takeoff(self) -> None:
        self._set_phase(Phase.TAKEOFF)
        tel = self.link.telemetry
        self.link.arm()
        self._home = tel.pos_enu.copy()
        self.link.takeoff()
        climb_time = self.mission.height / 0.5 + 15.0
        self._wait(
            lambda: (
                tel.mode == Px4Mode.LOITER
                and tel.landed != "on ground"
                and abs(tel.pos_enu[2] - self._home[2] - self.mission.height) < 0.3
            ),
            climb_time,
            "take-off to the mission height",
            abortable=True,
        )

    def _reference(self, t: float) -> Setpoint:
        """The setpoint at clock time t: the path is relative to home (where it armed)."""
        sp = self.mission.path.sample(t - self._path_t0)
        return Setpoint(sp.pos + self._home, sp.vel, sp.acc, sp.yaw, sp.yaw_rate)

    def _enter_offboard(self) -> None:
        self._set_phase(Phase.OFFBOARD)
        tel = self.link.telemetry
        self._path_t0 = self.clock.now() + LEAD_IN
        self.streamer.set_source(self._reference)
        if not self.clock.lockstep:
            self.streamer.start()
        for _ in range(5):  # a few setpoints out first: PX4's proof of life
            self._tick()
        self.link.set_mode(Px4Mode.OFFBOARD)
        self._wait(lambda: tel.mode == Px4Mode.OFFBOARD, 3.0, "OFFBOARD in the heartbeat")

    def _fly_segments(self) -> None:
        self._set_phase(Phase.FLYING)
        tel = self.link.telemetry
        safety = self.mission.safety
        end = self._path_t0 + self.mission.duration
        while self.clock.now() < end:
            if self._abort_reason:
                raise Abort(self._abort_reason)
            if self.link.state == LinkState.LOST:
                raise LinkLost("link lost during the segments")
            if tel.mode != Px4Mode.OFFBOARD:
                why = tel.texts[-1].text if tel.texts else "no reason given"
                raise Abort(
                    f"the vehicle left offboard ({tel.mode.label if tel.mode else '?'}: {why})"
                )
            offset = tel.pos_enu - self._home
            if math.hypot(offset[0], offset[1]) > safety.geofence_radius:
                raise Abort(
                    f"geofence: {math.hypot(offset[0], offset[1]):.1f} m from home "
                    f"(limit {safety.geofence_radius:g} m)"
                )
            if offset[2] > safety.geofence_height:
                raise Abort(
                    f"geofence: {offset[2]:.1f} m above home (limit {safety.geofence_height:g} m)"
                )
            speed = math.hypot(tel.vel_enu[0], tel.vel_enu[1])
            if speed > safety.max_speed:
                raise Abort(f"speed {speed:.1f} m/s over the limit ({safety.max_speed:g} m/s)")
            t_path = self.clock.now() - self._path_t0
            i = self.mission.path.segment_at(max(0.0, t_path))
            ref = self._reference(self.clock.now())
            err = float(np.linalg.norm(tel.pos_enu[:2] - ref.pos[:2]))
            self.progress(
                Phase.FLYING, self.mission.segments[i].name, t_path, self.mission.duration, err
            )
            self._tick()

    def _land(self, phase: Phase) -> None:
        self._set_phase(phase)
        tel = self.link.telemetry
        try:
            self.link.set_mode(Px4Mode.LOITER)  # leave offboard before the stream stops
        finally:
            self.streamer.set_source(None)
        self.link.land()
        self._wait(
            lambda: tel.landed == "on ground" and not tel.armed,
            self.mission.height / 0.3 + 20.0,
            "landing and disarm",
        )

    def _abort_landing(self, result: FlightResult) -> None:
        """Hold `abort_hold` seconds, then land; a failure here is added to the reason."""
        self._set_phase(Phase.ABORTING)
        try:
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
        if not samples or math.isnan(self._path_t0):
            return
        t = np.array([s.time for s in samples]) - self._path_t0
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
            )
