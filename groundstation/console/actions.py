"""The console's actions on the vehicle, each with its refusals: arm, disarm, take off, hold,
land, return, kill (repeated until the vehicle says it disarmed), set a parameter.

Every action returns what it did or raises `Refused` with the reason, written to the
message log once (`records_refusal`). Hold, land and return leave offboard by a mode switch
before the trajectory's stream stops, never the other way round (a stream that stops first
is the vehicle's offboard-loss failsafe); a land or a return counts from the moment it is
asked for (`Mode.LANDING`, `Mode.RETURNING`), so a trajectory started meanwhile is refused
rather than cancel it. A take-off yields to any hold, land, return or kill asked for while
it arms.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from common.mavlink.dialect import LandedState, Severity
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import Refused
from groundstation.console.context import ConsoleContext, records_refusal
from groundstation.console.message_log import LogKind
from groundstation.console.modes import Mode
from groundstation.console.trajectory import TrajectoryControl
from groundstation.flight.offboard import mode_to_arm
from groundstation.flight.session import Session
from groundstation.link.vehicle_link import KILL_CONFIRM, CommandError, LinkLost, VehicleLink

__all__ = ["Actions"]

GOING_DOWN = (Mode.LANDING, Mode.RETURNING)


class Actions:
    """The vehicle actions of the console over its context; `trajectory` is stopped once the
    vehicle has left offboard."""

    def __init__(self, ctx: ConsoleContext, trajectory: TrajectoryControl) -> None:
        self.ctx = ctx
        self.trajectory = trajectory
        self.abort_mission: Callable[[str], None] = lambda why: None
        """Set by the operator: a kill ends a mission flying too."""

    def _command(self, what: str, fn: Callable[..., None], *args: object) -> str:
        try:
            fn(*args)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"{what}: {exc}") from None
        self.ctx.note(LogKind.ACK, f"{what}: accepted")
        return f"{what}: accepted"

    @records_refusal("arm")
    def arm(self) -> str:
        """Arm (the vehicle's pre-arm checks apply)."""
        session, tel = self.ctx.need()
        if tel.armed:
            raise Refused("already armed")
        kills = session.link.kills
        self._mode_to_arm(session.link)
        return self._command("arm", session.link.arm, False, kills)

    @records_refusal("disarm")
    def disarm(self) -> str:
        """Disarm on the ground."""
        session, tel = self.ctx.need()
        if not tel.armed:
            raise Refused("not armed")
        if tel.landed != LandedState.ON_GROUND:
            raise Refused("in the air: land first (l), or kill (k)")
        return self._command("disarm", session.link.disarm)

    @records_refusal("take-off")
    def takeoff(self, height: float | None = None) -> str:
        """Take off to `height` (default the take-off height) above home; arms first."""
        session, tel = self.ctx.need()
        height = self.ctx.takeoff_height if height is None else height
        limit = self.ctx.safety.geofence_height
        if tel.armed and tel.landed != LandedState.ON_GROUND:
            raise Refused("already flying")
        if not 0.5 <= height <= limit:
            raise Refused(f"take-off height {height:g} m is outside 0.5-{limit:g} m")
        link = session.link
        kills, overrides = link.kills, self.ctx.overrides
        try:
            session.params.set("MIS_TAKEOFF_ALT", float(height))
        except CommandError as exc:
            raise Refused(str(exc)) from None
        self.ctx.modes.transition(Mode.READY, "take-off", when=GOING_DOWN)

        def overridden() -> str:  # the operator killed, held, landed or returned meanwhile
            if link.kills != kills:
                return "killed: take-off cancelled"
            return "take-off cancelled by a later action" if self.ctx.overrides != overrides else ""

        if not tel.armed:
            self._mode_to_arm(link)
            self._command("arm", link.arm, False, kills, overridden)
        if why := overridden():
            raise Refused(why)
        return self._command(f"take-off to {height:g} m", link.takeoff)

    def _mode_to_arm(self, link: VehicleLink) -> None:
        """`mode_to_arm`, said in the log only when it switched the mode."""
        try:
            switched = mode_to_arm(link)
        except CommandError as exc:
            raise Refused(str(exc)) from None
        except LinkLost as exc:
            raise Refused(f"arm: {exc}") from None
        if switched:
            self.ctx.note(LogKind.ACK, "mode AUTO.LOITER, to arm: accepted")

    def _leave_offboard(self, what: str, fn: Callable[[], None], to: Mode) -> str:
        """Leave offboard by `fn`, in mode `to` (LEAVING for a hold, LANDING or RETURNING)
        from the moment it is asked for (the heartbeat shows the vehicle's new mode up to a
        second later); the trajectory stops once the vehicle has accepted, and a refusal
        puts back the mode it was in, if nothing changed it meanwhile."""
        _, tel = self.ctx.need()
        self.ctx.override()  # first: a take-off under way yields, armed yet or not
        if not tel.armed:
            raise Refused("not armed")
        before = self.ctx.modes.transition(to, what)
        if before is None:
            raise Refused(f"not while {self.ctx.modes.mode.value}")
        try:
            result = self._command(what, fn)
        except BaseException:
            self.ctx.modes.transition(before, f"{what} refused", when=(to,))
            raise
        self.trajectory.clear()  # only after the vehicle left offboard
        if to == Mode.LEAVING:
            self.ctx.modes.transition(Mode.READY, "holding", when=(Mode.LEAVING,))
        return result

    @records_refusal("hold")
    def hold(self) -> str:
        """Hold where the vehicle is (AUTO.LOITER), then stop streaming."""
        session, _ = self.ctx.need()
        return self._leave_offboard(
            "hold", lambda: session.link.set_mode(Px4Mode.LOITER), Mode.LEAVING
        )

    @records_refusal("land")
    def land(self) -> str:
        """Land where the vehicle is."""
        session, tel = self.ctx.need()
        if tel.armed and tel.landed == LandedState.ON_GROUND:
            raise Refused("on the ground already")
        return self._leave_offboard("land", session.link.land, Mode.LANDING)

    @records_refusal("return")
    def return_to_launch(self) -> str:
        """Return home and land."""
        session, _ = self.ctx.need()
        return self._leave_offboard("return", session.link.return_to_launch, Mode.RETURNING)

    @records_refusal("kill")
    def kill(self) -> str:
        """Motors off now, wherever the vehicle is (the UI asks first). Always sent."""
        if self.ctx.session is None:
            raise Refused("not connected")
        link = self.ctx.session.link
        self.ctx.override()
        link.kill()
        self.abort_mission("killed by the operator")
        self.trajectory.clear()
        self.ctx.modes.transition(
            Mode.READY, "killed", when=(Mode.TRAJECTORY, Mode.LEAVING, *GOING_DOWN)
        )
        self.ctx.note(LogKind.INFO, "KILL sent: motors off", Severity.ALERT)
        threading.Thread(target=self._confirm_kill, args=(link,), daemon=True).start()
        return "kill sent"

    def _confirm_kill(self, link: VehicleLink) -> None:
        """Repeat the kill until the heartbeat says disarmed, and tell the operator which."""
        if link.confirm_kill():
            self.ctx.note(LogKind.INFO, "KILL confirmed: the vehicle reports disarmed")
        else:
            self.ctx.note(
                LogKind.INFO,
                f"KILL NOT confirmed: the vehicle still reports armed after {KILL_CONFIRM:g} s"
                " (kill again, or cut its power)",
                Severity.EMERGENCY,
            )

    @records_refusal("set")
    def set_param(self, name: str, value: float) -> str:
        """Set a vehicle parameter (its range is checked by the vehicle)."""
        session, _ = self.ctx.need()
        name = name.strip().upper()
        if not name:
            raise Refused("which parameter?")
        try:
            _, typed = session.params.read_for_set(name, value)
            got = session.params.set(name, typed, integer=isinstance(typed, int))
        except CommandError as exc:
            raise Refused(str(exc)) from None
        self.ctx.parameters[name] = got
        self.ctx.note(LogKind.ACK, f"{name} = {got:g}")
        return f"{name} = {got:g}"

    def reread(self, session: Session, names: list[str]) -> None:
        """Read `names` again into the parameter list (those in it); one that does not
        answer leaves the list: its value is not known."""
        for name in names:
            if name in self.ctx.parameters:
                try:
                    self.ctx.parameters[name] = session.params.get(name)
                except CommandError:
                    del self.ctx.parameters[name]
