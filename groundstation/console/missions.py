"""A mission flown from the console: the mission runner in a thread of its own
(`Mode.MISSION`), which drives the flight's time while it flies; its phases in the message
log, its result in the flight log, what it set read again afterwards.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from common.mavlink.dialect import Severity
from groundstation.console.actions import Actions
from groundstation.console.api import Refused
from groundstation.console.context import ConsoleContext, records_refusal
from groundstation.console.flight_record import FlightRecord
from groundstation.console.message_log import LogKind
from groundstation.console.modes import Mode
from groundstation.console.trajectory import TrajectoryControl
from groundstation.flight.result import FlightResult
from groundstation.flight.session import Session
from groundstation.mission.runner import MissionRunner, Phase
from groundstation.mission.schema import Mission, MissionError, load_mission

__all__ = ["SETPOINT_RATE", "MissionControl"]

SETPOINT_RATE = 50.0
"""[Hz] The console's setpoint stream (a mission streams at its own rate while it flies)."""


class MissionControl:
    """The console's missions, one at a time."""

    def __init__(
        self,
        ctx: ConsoleContext,
        trajectory: TrajectoryControl,
        record: FlightRecord,
        actions: Actions,
    ) -> None:
        self.ctx = ctx
        self.trajectory = trajectory
        self.record = record
        self.actions = actions
        self.runner: MissionRunner | None = None
        self.phase: Phase | None = None
        self.result: FlightResult | None = None
        """The last mission's."""

    @records_refusal("mission")
    def fly_file(self, path: str) -> str:
        """`fly` a mission file."""
        try:
            mission = load_mission(path)
        except MissionError as exc:
            raise Refused(str(exc)) from None
        return self.fly(mission)

    @records_refusal("mission")
    def fly(self, mission: Mission, done: Callable[[FlightResult], None] | None = None) -> str:
        """Fly a mission in a thread of its own (from the ground: it arms and takes off);
        `done(result)` is called when it ends."""
        session, tel = self.ctx.need()
        if tel.armed:
            raise Refused("a mission starts on the ground, disarmed: land first")
        self.trajectory.clear()
        self.ctx.modes.transition(Mode.READY, "a mission", when=(Mode.TRAJECTORY,))

        def progress(phase: Phase, segment: str, t: float, total: float, err: float) -> None:
            if phase != self.phase:
                self.ctx.note(LogKind.INFO, f"mission {mission.name}: {phase.value}")
            self.phase = phase

        runner = MissionRunner(mission, session, progress)
        with self.ctx.advance_lock:  # the driver's advance in flight ends first
            if self.ctx.modes.transition(Mode.MISSION, f"mission {mission.name}") is None:
                raise Refused(f"not while {self.ctx.modes.mode.value}")
            self.runner = runner
            self.ctx.mission_name = mission.name
            self.result = None
        threading.Thread(
            target=self._run,
            args=(runner, session, done),
            name=f"mission {mission.name}",
            daemon=True,
        ).start()
        return f"flying mission {mission.name}"

    def _run(
        self,
        runner: MissionRunner,
        session: Session,
        done: Callable[[FlightResult], None] | None,
    ) -> None:
        mission = runner.mission
        result = runner.run()
        session.streamer.set_rate(SETPOINT_RATE)
        self.result = result
        self.record.pending = result
        with self.ctx.lock:
            self.runner = None
            self.ctx.mission_name = None
            self.ctx.modes.transition(Mode.READY, "mission ended", when=(Mode.MISSION,))
        if not session.link.telemetry.armed:
            self.record.finish(session, result)
        passed = sum(c.passed for c in result.checks)
        why = f" ({result.reason})" if result.reason else ""
        self.ctx.note(
            LogKind.INFO,
            f"mission {mission.name}: {result.outcome.value}, {passed} of "
            f"{len(result.checks)} checks passed{why}",
        )
        self.actions.reread(session, [*result.params_set, "MIS_TAKEOFF_ALT"])  # what it set
        if result.params_kept:
            self.ctx.note(
                LogKind.REFUSED,
                "not put back, the vehicle keeps the mission's value: "
                + ", ".join(result.params_kept),
                Severity.ALERT,
            )
        if done is not None:
            done(result)

    def abort_for(self, why: str) -> None:
        """End the mission flying, if one is (a kill, the console closing)."""
        if self.runner is not None:
            self.runner.abort(why)

    @records_refusal("abort")
    def abort(self) -> str:
        """Abort the mission being flown (it holds, then lands)."""
        if self.runner is None:
            raise Refused("no mission is flying")
        self.runner.abort()
        self.ctx.note(LogKind.INFO, "mission abort asked: holding, then landing")
        return "aborting"
