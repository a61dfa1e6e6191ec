"""What the commander does about its watchers' alarms (PX4's failsafe actions): once per
tick of an armed vehicle, the watchers of `autopilot.failsafes` in PX4's order, and each
alarm's action taken through the commander's own requests: return, land, hold in a
failsafe, hand over to the R/C pilot, stop the motors, disarm after landing.

The watchers decide what happened; `FailsafeActions` acts, in the order the watchers speak,
each action seen by the watchers after it (a return started by the battery is a mode the
geofence does not restart). On losing the position estimate in flight, COM_POSCTL_NAVL says
what to do: hold level at this height (then land after COM_FAIL_ACT_T), land level at once,
or hand over to the R/C pilot if there is one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.failsafes import Alarm, Failsafe, Response, failsafe_alarm
from autopilot.vehicle_backend import VehicleState
from common.mavlink.dialect import Severity
from common.mavlink.px4 import PositionLossAction, Px4Mode

if TYPE_CHECKING:
    from autopilot.commander import Commander

__all__ = ["FailsafeActions"]


class FailsafeActions:
    """The watchers' alarms turned into the commander's actions, for one vehicle."""

    def __init__(self, commander: Commander) -> None:
        self.c = commander
        self.position_lost = False
        """The position estimate went in flight and is not back yet (acted on once)."""
        self.taken = 0
        """Failsafe actions taken (a hold, a return, a landing, a hand-over, motors off)."""

    def armed(self) -> None:
        """A new flight: a position lost before it is forgotten."""
        self.position_lost = False

    def hold(self, st: VehicleState, why: Failsafe) -> None:
        """Start failsafe `why`: hold here (AUTO.LOITER), level if there is no position."""
        c = self.c
        self.taken += 1
        c.failsafe.start(why, st.time)
        c.modes.enter(Px4Mode.LOITER)
        c.nav.hold(st)  # level, without a position
        level = "" if st.position_ok else " level at this height"
        c.say(Severity.CRITICAL, f"Failsafe: {why.value}, holding{level}")

    def _position(self, st: VehicleState, flying: bool) -> None:
        """COM_POSCTL_NAVL when the position estimate goes; a hold again when it is back."""
        c = self.c
        if st.position_ok:
            if self.position_lost:
                self.position_lost = False
                c.say(Severity.INFO, "Position estimate back")
                if c.failsafe.active == Failsafe.POSITION_LOSS:
                    c.failsafe.clear()
                    c.nav.hold(st)
            return
        if self.position_lost or not flying:
            return
        self.position_lost = True
        self.taken += 1
        act = PositionLossAction(c.params.position_loss_action)
        if act == PositionLossAction.RC and st.rc_ok:
            c.release(st, "position estimate lost")
        elif act == PositionLossAction.ALTITUDE and c.mode != Px4Mode.LAND:
            self.hold(st, Failsafe.POSITION_LOSS)
        else:
            c.say(Severity.CRITICAL, "Failsafe: position estimate lost, landing level")
            c.land(st)

    def _act(self, alarm: Alarm | None, st: VehicleState) -> None:
        """Announce a watcher's alarm and make its response."""
        if alarm is None:
            return
        c = self.c
        c.say(alarm.severity, alarm.text)
        if alarm.response is not None:
            self.taken += 1
        if alarm.response == Response.RETURN:
            c.rtl(st)
        elif alarm.response == Response.LAND:
            c.land(st)
        elif alarm.response == Response.MOTORS_OFF:
            c.disarm(st, force=True, why="failsafe")

    def update(self, st: VehicleState) -> None:
        """The watchers, in PX4's order: battery, geofence, position and offboard loss, the
        failsafe's action once its hold is over, landing."""
        c = self.c
        p = c.params
        flying = c.armed and not st.landed
        self._act(c.battery.update(st.battery.remaining, p, flying, c.mode), st)
        if not st.landed:
            self._act(c.fence.update(st.pos_enu - c.home_enu, p, c.mode), st)
        self._position(st, flying)
        if not c.armed:
            return  # handed over to the R/C pilot
        if c.mode == Px4Mode.OFFBOARD and not c.offboard_fresh(st.time):
            self.hold(st, Failsafe.OFFBOARD_LOSS)
        why = c.failsafe.active
        if why is not None and c.failsafe.action_due(st.time, p.failsafe_hold_time):
            self._act(failsafe_alarm(why, p), st)
        touched_down, disarm = c.landing.update(st, p)
        if touched_down:
            c.say(Severity.INFO, "Landing detected")
        if disarm is not None:
            c.disarm(st, why=disarm)
