"""The console's trajectory in flight: started from a `Plan` the form built (the trajectory
is built once, in the form; here it is only flown), entered in offboard the PX4 way, paused
and resumed, watched, stopped.

A plan is flown only from where it was planned to begin (within `START_TOLERANCE`) and
against the limits it was checked with: the form plans again as the vehicle moves. While a
trajectory streams (`Mode.TRAJECTORY`), the flight watch (`groundstation.flight.watch`)
judges every tick of the driver thread: a lost link, a vehicle that disarmed or left
offboard on its own stop the stream and say why (the operator then takes over: a trajectory,
land); the geofence or the speed limit make the console hold.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from common.mavlink.dialect import LandedState, Severity
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import Refused
from groundstation.console.context import ConsoleContext, records_refusal
from groundstation.console.message_log import LogKind
from groundstation.console.modes import Mode
from groundstation.flight.offboard import LEAD_IN, enter_offboard
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.session import Session
from groundstation.flight.watch import Concern, FlightWatch
from groundstation.link.vehicle_link import CommandError, LinkLost
from groundstation.trajectories.catalog import Plan

__all__ = ["FLYABLE", "START_TOLERANCE", "TrajectoryControl"]

FLYABLE = (Px4Mode.LOITER, Px4Mode.POSCTL, Px4Mode.OFFBOARD)
"""Modes from which a trajectory may start."""
START_TOLERANCE = 0.3
"""[m] How far from where a plan begins the vehicle may be when it is flown."""


class TrajectoryControl:
    """The one trajectory the console flies at a time; `hold` is the console's hold action
    (for the geofence and the speed limit)."""

    def __init__(self, ctx: ConsoleContext, hold: Callable[[], object] | None = None) -> None:
        self.ctx = ctx
        self.hold = hold or (lambda: None)
        self.player: TrajectoryPlayer | None = None
        self.planned: np.ndarray | None = None
        """The whole path being flown (world ENU), for the plots."""
        self.watch: FlightWatch | None = None
        self._finished_noted = False
        self._holding = False  # a hold asked for by the watch, until its concern is gone

    @records_refusal("start")
    def start(self, plan: Plan) -> str:
        """Fly `plan` from where the vehicle is: its start streamed first, then offboard."""
        session, tel = self.ctx.need()
        if not tel.armed or tel.landed == LandedState.ON_GROUND:
            raise Refused("not flying: take off first (t)")
        self._not_going_down()
        if tel.mode not in FLYABLE:
            raise Refused(
                f"the vehicle is in {tel.mode.label if tel.mode else '?'}: hold first (h)"
            )
        self._check(plan)
        home = self.ctx.home()
        player = TrajectoryPlayer(plan.trajectory, home, session.clock.now() + LEAD_IN, plan.title)
        with self.ctx.lock:
            if self.ctx.modes.transition(Mode.TRAJECTORY, f"start {plan.title}") is None:
                raise Refused(f"not while {self.ctx.modes.mode.value}")
            self.player = player
            self.planned = plan.path + home
            self.watch = FlightWatch(plan.fence, plan.max_speed, home)
            self._finished_noted = False

        def lead_in(seconds: float) -> None:
            self._pass_time(session, seconds)
            self._not_going_down()  # a land or a return asked for meanwhile wins

        try:
            switched = enter_offboard(session.link, session.streamer, player.reference, lead_in)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"offboard: {exc}") from None
        except Refused:
            self.clear()
            self.ctx.modes.transition(Mode.READY, "start refused", when=(Mode.TRAJECTORY,))
            raise
        if switched:
            self.ctx.note(LogKind.ACK, "offboard: accepted")
        self.ctx.note(LogKind.INFO, f"flying {plan.title} ({plan.duration:.0f} s)")
        return f"flying {plan.title}"

    def _check(self, plan: Plan) -> None:
        """Refused unless `plan` was checked with the console's limits and begins where the
        vehicle is."""
        if plan.fence != self.ctx.fence or plan.max_speed != self.ctx.safety.max_speed:
            raise Refused("the plan was checked against other limits: plan it again")
        moved = math.dist(plan.start, self.ctx.start_point())
        if moved > START_TOLERANCE:
            raise Refused(
                f"the vehicle is {moved:.1f} m from where {plan.title} was planned to begin: "
                "plan it again (s)"
            )

    def _pass_time(self, session: Session, seconds: float) -> None:
        """Let `seconds` of flight time pass (setpoints go out meanwhile; in lockstep the
        driver thread advances the time)."""
        clock = session.clock
        end = clock.now() + seconds
        while clock.now() < end:
            time.sleep(0.005 if clock.lockstep else 0.02)

    def _not_going_down(self) -> None:
        mode = self.ctx.modes.mode
        if mode in (Mode.LANDING, Mode.RETURNING):
            raise Refused(f"{mode.value}: hold first (h)")

    @records_refusal("pause")
    def toggle_pause(self) -> str:
        """Pause the trajectory (hold its current point, still in offboard) or resume it."""
        session, _ = self.ctx.need()
        with self.ctx.lock:
            player = self.player
            if player is None or not session.streamer.streaming:
                raise Refused("no trajectory is flying")
            now = session.clock.now()
            if not player.paused:
                player.pause(now)
                self.ctx.note(LogKind.INFO, f"{player.name} paused")
                return "paused"
            player.resume(now)
            self.ctx.note(LogKind.INFO, f"{player.name} resumed")
            return "resumed"

    def clear(self) -> None:
        """No trajectory: the stream stops (the mode is the caller's)."""
        with self.ctx.lock:
            if self.ctx.session is not None:
                self.ctx.session.streamer.set_source(None)
            self.player = None
            self.planned = None
            self.watch = None

    def flying(self, now: float) -> bool:
        """A trajectory is being flown (not paused, not finished)."""
        player = self.player
        return player is not None and not player.paused and not player.finished(now)

    def tick(self, session: Session, now: float) -> None:
        """The driver thread's look at the trajectory: its end said once, and the flight
        watch's verdict acted on."""
        player, watch = self.player, self.watch
        if player is None or watch is None:
            return
        if player.finished(now) and not self._finished_noted:
            self._finished_noted = True
            self.ctx.note(LogKind.INFO, f"{player.name} finished: holding its end point")
        if self.ctx.modes.mode != Mode.TRAJECTORY:
            return
        verdict = watch.check(session.link.telemetry, session.link.state)
        if verdict is None:
            self._holding = False
        elif verdict.concern == Concern.LINK_LOST:
            # a stream the operator cannot watch stops, and the vehicle's failsafe holds, then
            # lands (a downlink lost alone would let it fly on, unseen)
            self._stop(
                player,
                LogKind.LINK,
                f"link lost: {player.name} stopped; the vehicle's failsafe holds, then lands",
            )
        elif verdict.concern in (Concern.DISARMED, Concern.LEFT_OFFBOARD):
            # the console shows what the vehicle does, not what it was asked
            self._stop(player, LogKind.REFUSED, f"{verdict.reason}: {player.name} stopped")
        elif not self._holding:
            self._holding = True
            self.ctx.note(LogKind.REFUSED, f"{verdict.reason}: holding", Severity.CRITICAL)
            threading.Thread(target=self._safe_hold, daemon=True).start()

    def _stop(self, player: TrajectoryPlayer, kind: LogKind, text: str) -> None:
        with self.ctx.lock:
            if self.player is not player:  # the operator started another meanwhile
                return
            self.clear()
            self.ctx.modes.transition(Mode.READY, text, when=(Mode.TRAJECTORY,))
        self.ctx.note(kind, text, Severity.CRITICAL)

    def _safe_hold(self) -> None:
        with contextlib.suppress(Refused):  # a refusal is in the message log already
            self.hold()
