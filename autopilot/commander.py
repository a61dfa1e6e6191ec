"""The commander (PX4's): flight modes, arming and its checks, failsafes, and which setpoint
the vehicle flies, offboard or from the navigator.

Every request (arm, a mode, take-off, land, ...) returns an `Outcome`: a MAVLink result and,
when refused, the reason, which the endpoint sends as COMMAND_ACK and STATUSTEXT. `update`
runs once per endpoint tick on the vehicle's state: its watchers (`autopilot.failsafes`:
the offboard setpoints' age, COM_OF_LOSS_T, the battery, the geofence and the landing) say
what happened, the commander acts, and it returns whether the motors should run and the
setpoint to fly. No MAVLink encoding here; time is the vehicle's clock.

Failsafe on offboard loss: hold (AUTO.LOITER) for COM_FAIL_ACT_T, then COM_OBL_RC_ACT
(default: land). PX4's default action is position mode, which needs R/C; this vehicle has
none, so holding is the closest and the landing follows (docs/px4-compat.md). On losing the
position estimate in flight (`VehicleState.position_ok`), COM_POSCTL_NAVL: level at the
current height then land, land level at once, or hand over to the R/C pilot (the bridge's
`release`); modes that need a position are refused until it is back.

Why one module of 400 lines: PX4's mode and arming rules are one state machine, a
method per request with its refusals; the watchers are `autopilot.failsafes`, the tasks
of the auto modes `autopilot.navigator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from autopilot.failsafes import (
    Alarm,
    BatteryLevel,
    BatteryWatch,
    Failsafe,
    FailsafeTimer,
    FenceWatch,
    LandingWatch,
    Response,
    failsafe_alarm,
)
from autopilot.mission import MissionItem
from autopilot.navigator import NavEventKind, Navigator, TaskKind
from autopilot.vehicle_backend import VehicleState
from common.frames import geodetic_to_local
from common.mavlink.dialect import LandedState, Severity, mavlink
from common.mavlink.px4 import PositionLossAction, Px4Mode
from sim.gains import CommanderParams
from sim.setpoint import as_setpoint, copy_setpoint

__all__ = ["Commander", "Event", "EventKind", "Outcome"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED

NO_RC_MODES = {Px4Mode.MANUAL, Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.ACRO}
POSITION_MODES = {
    Px4Mode.POSCTL,
    Px4Mode.LOITER,
    Px4Mode.MISSION,
    Px4Mode.RTL,
    Px4Mode.TAKEOFF,
    Px4Mode.OFFBOARD,
}
"""Modes that fly to positions or speeds: refused without a position estimate."""
PLAN_MODES = {Px4Mode.OFFBOARD, Px4Mode.TAKEOFF, Px4Mode.MISSION, Px4Mode.LAND, Px4Mode.RTL}
"""Modes that fly a plan or a stream, not a hold: a vehicle taken over in the air (a forced
arm after a release to the R/C) leaves them for AUTO.LOITER, where it is."""
NO_ARMING_MODES = {Px4Mode.LAND, Px4Mode.RTL}
"""Modes PX4 refuses to arm in (`mode_req_prevent_arming`: Land, Return, and others this
vehicle does not have); a disarm leaves them for the mode after disarming."""


@dataclass(frozen=True)
class Outcome:
    """A request's result (MAV_RESULT) and, if refused, why."""

    result: int
    reason: str = ""

    @property
    def ok(self) -> bool:
        """Accepted."""
        return self.result == ACCEPTED


class EventKind(Enum):
    """How the endpoint announces an event."""

    TEXT = "text"  # a STATUSTEXT
    REACHED = "reached"  # MISSION_ITEM_REACHED of item `seq`
    CURRENT = "current"  # MISSION_CURRENT


@dataclass(frozen=True)
class Event:
    """A state change or refusal to announce (STATUSTEXT), or a mission report."""

    severity: Severity
    text: str
    kind: EventKind = EventKind.TEXT
    seq: int = -1


REPORTED = {NavEventKind.REACHED: EventKind.REACHED, NavEventKind.CURRENT: EventKind.CURRENT}
"""Navigator events the endpoint turns into mission messages."""


def _accept() -> Outcome:
    return Outcome(ACCEPTED)


@dataclass
class Commander:
    """Modes, arming and failsafes of one vehicle."""

    params: CommanderParams
    origin: tuple[float, float, float]
    mode: Px4Mode = Px4Mode.POSCTL
    armed: bool = False
    home_enu: np.ndarray = field(default_factory=lambda: np.zeros(3))
    events: list[Event] = field(default_factory=list)
    nav: Navigator = field(init=False)
    failsafe: FailsafeTimer = field(default_factory=FailsafeTimer)
    battery: BatteryWatch = field(default_factory=BatteryWatch)
    fence: FenceWatch = field(default_factory=FenceWatch)
    landing: LandingWatch = field(default_factory=LandingWatch)
    _offboard_sp: np.ndarray | None = None
    _offboard_time: float = -math.inf
    _takeoff_height: float = 2.5  # above home, for a take-off started on arming
    released: bool = False
    """The last disarm was a hand-over to the R/C pilot, not a motor stop."""
    _position_lost: bool = False
    _after_disarm: Px4Mode = field(init=False)
    """The last mode the user chose that allows arming: where a disarm returns (PX4's
    `UserModeIntention::onDisarm`, `_nav_state_after_disarming`)."""

    def __post_init__(self) -> None:
        self.nav = Navigator(self.params, self.origin)
        self._after_disarm = self.mode

    def set_params(self, params: CommanderParams) -> None:
        """New commander parameters (take effect at once)."""
        self.params = params
        self.nav.params = params

    def _say(self, severity: Severity, text: str) -> None:
        self.events.append(Event(severity, text))

    def _refuse(self, result: int, text: str) -> Outcome:
        self._say(Severity.CRITICAL, text)
        return Outcome(result, text)

    def _enter(self, mode: Px4Mode) -> None:
        if mode != self.mode:
            self.mode = mode
            self._say(Severity.INFO, f"Mode {mode.label}")

    def _choose(self, mode: Px4Mode) -> None:
        """Enter a mode the user asked for (not a failsafe's); PX4 keeps it for after a
        disarm unless it prevents arming or is a take-off."""
        self._enter(mode)
        if mode not in NO_ARMING_MODES and mode != Px4Mode.TAKEOFF:
            self._after_disarm = mode

    @property
    def home_alt_amsl(self) -> float:
        """Home's altitude above mean sea level [m]."""
        return self.origin[2] + float(self.home_enu[2])

    # -- requests -----------------------------------------------------------------------

    def offboard_fresh(self, now: float) -> bool:
        """Offboard setpoints arrived within COM_OF_LOSS_T."""
        return now - self._offboard_time <= self.params.offboard_loss_timeout

    def offboard_input(self, sp: np.ndarray, now: float) -> None:
        """A valid offboard setpoint (world ENU) arrived: proof of life in every mode."""
        as_setpoint(sp)
        self._offboard_sp = copy_setpoint(sp)
        self._offboard_time = now

    def preflight_problem(self, st: VehicleState) -> str | None:
        """Why the vehicle may not arm or take off now (None: it may)."""
        if st.vehicle_problem:
            return st.vehicle_problem
        if not st.estimator_ok:
            return "estimator not ready"
        if st.gps.fix_type < 3:
            return "no 3D GPS fix"
        if st.battery.remaining < self.params.battery_critical:
            return f"battery at {st.battery.remaining:.0%}"
        return None

    def _arm_problem(self, st: VehicleState) -> str | None:
        """Why an arm (not forced) is refused now (None: it is not)."""
        problem = self.preflight_problem(st)
        if problem is None and not st.landed:
            problem = "not landed"
        if problem is None and self.mode == Px4Mode.OFFBOARD and not self.offboard_fresh(st.time):
            problem = "no offboard setpoints"
        if problem is None and self.mode == Px4Mode.MISSION and not self.nav.mission:
            problem = "no mission"
        if problem is None and self.mode in NO_ARMING_MODES:
            problem = "Mode not suitable for arming"  # PX4's words (modeCheck.cpp)
        return problem

    def arm(self, st: VehicleState, force: bool = False) -> Outcome:
        """Arm the motors (checks first, unless forced)."""
        if self.armed:
            return _accept()
        if not force and (problem := self._arm_problem(st)):
            return self._refuse(REJECTED, f"Arming denied: {problem}")
        self.armed = True
        self.released = False
        self._position_lost = False
        self.landing.armed(st.time)
        if st.landed:  # a take-over in the air keeps home where the flight began
            self.home_enu = st.pos_enu.copy()
            self.nav.home = self.home_enu
        self._say(Severity.INFO, "Armed" + (" (forced)" if force else ""))
        if not st.landed:  # taken over (forced): it holds where it is, whatever was pending
            if self.mode in PLAN_MODES:
                self._enter(Px4Mode.LOITER)
            self.nav.hold(st)
        elif self.mode == Px4Mode.TAKEOFF:
            self.nav.takeoff(st, self.home_enu[2] + self._takeoff_height)
        elif self.mode == Px4Mode.MISSION:
            self.nav.start_mission(st)
        else:
            self.nav.hold(st)
        return _accept()

    def disarm(self, st: VehicleState, force: bool = False, why: str = "") -> Outcome:
        """Stop the motors; refused in the air unless forced (then it is a kill)."""
        if not self.armed:
            return _accept()
        if not force and not st.landed:
            return self._refuse(DENIED, "Disarming denied: not landed")
        text = "Disarmed" + (f": {why}" if why else "")
        if force and not st.landed:
            self._disarmed(False, Severity.CRITICAL, "Killed in flight: motors off")
        else:
            self._disarmed(False, Severity.INFO, text)
        return _accept()

    def _disarmed(self, released: bool, severity: Severity, text: str) -> None:
        """No longer armed here (a disarm, a kill, a release, a termination), said with
        `text`: nothing left to fly, no failsafe, the mode after disarming (no take-off,
        offboard stream or mission left pending for the next arm)."""
        self.armed = False
        self.released = released
        self.nav.clear()
        self._say(severity, text)
        self._leave_failsafe()
        self._enter(self._after_disarm)

    def release(self, st: VehicleState, why: str) -> None:
        """The vehicle let go (an arm that came to nothing, or control handed to the R/C
        pilot): disarmed here without stopping any motor; commanding again takes a new arm."""
        if not self.armed:
            return
        if st.armed:  # the motors turn: the pilot flies
            self._disarmed(
                True, Severity.CRITICAL, f"Released to the R/C pilot: {why}; arm to take over"
            )
        else:
            self._disarmed(True, Severity.WARNING, f"Disarmed: {why}")

    def takeoff(self, st: VehicleState, alt_amsl: float = math.nan) -> Outcome:
        """Take off to `alt_amsl` (NaN or below home + MIS_TAKEOFF_ALT: to that height).

        Accepted disarmed too (QGroundControl's order): the climb starts on arming."""
        problem = self.preflight_problem(st)
        if problem:
            return self._refuse(REJECTED, f"Takeoff denied: {problem}")
        home_alt = self.home_alt_amsl if self.armed else self.origin[2] + float(st.pos_enu[2])
        minimum = self.params.takeoff_altitude
        height = alt_amsl - home_alt if math.isfinite(alt_amsl) else minimum
        if height < minimum:
            if math.isfinite(alt_amsl):
                self._say(Severity.INFO, "Using minimum takeoff altitude")
            height = minimum
        self._takeoff_height = height
        self._leave_failsafe()
        self._enter(Px4Mode.TAKEOFF)
        if self.armed:
            self.nav.takeoff(st, self.home_enu[2] + height)
        return _accept()

    def set_mode(self, mode: Px4Mode, st: VehicleState) -> Outcome:
        """Switch flight mode (DO_SET_MODE, SET_MODE); refused when not possible now."""
        if mode in NO_RC_MODES:
            return self._refuse(REJECTED, f"Switching to {mode.label} is not available: no R/C")
        if mode == Px4Mode.READY:
            return self._refuse(REJECTED, "Switching to AUTO.READY is not available")
        if mode in POSITION_MODES and self.armed and not st.position_ok:
            return self._refuse(REJECTED, f"Switching to {mode.label} denied: no position")
        if mode == Px4Mode.OFFBOARD:
            if not self.offboard_fresh(st.time):
                return self._refuse(REJECTED, "Switching to Offboard is currently not available")
            self._leave_failsafe()
            self._choose(mode)
            return _accept()
        if mode == Px4Mode.TAKEOFF:
            return self.takeoff(st)
        if mode == Px4Mode.MISSION:
            if not self.nav.mission:
                return self._refuse(REJECTED, "Switching to AUTO.MISSION denied: no mission")
            self._leave_failsafe()
            self._choose(mode)
            if self.armed:
                self.nav.start_mission(st)
            return _accept()
        if mode == Px4Mode.LAND:
            return self.land(st)
        if mode == Px4Mode.RTL:
            return self.rtl(st)
        self._leave_failsafe()
        self._choose(mode)  # POSCTL, LOITER: hold here
        self.nav.hold(st)
        return _accept()

    def land(self, st: VehicleState) -> Outcome:
        """Land where the vehicle is."""
        self._leave_failsafe()
        self._enter(Px4Mode.LAND)
        if self.armed:
            self.nav.land(st)
        return _accept()

    def rtl(self, st: VehicleState) -> Outcome:
        """Return home and land."""
        if not self.armed:
            return self._refuse(REJECTED, "Return denied: not armed")
        if not st.position_ok:
            return self._refuse(REJECTED, "Return denied: no position")
        self._leave_failsafe()
        self._enter(Px4Mode.RTL)
        self.nav.rtl(st, self.home_enu)
        return _accept()

    def reposition(
        self,
        st: VehicleState,
        lat: float,
        lon: float,
        alt_amsl: float,
        yaw_enu: float = math.nan,
        speed: float = math.nan,
    ) -> Outcome:
        """Fly to a geodetic point and hold there (DO_REPOSITION); NaN keeps a coordinate."""
        if not self.armed or st.landed:
            return self._refuse(REJECTED, "Reposition denied: not flying")
        if not st.position_ok:
            return self._refuse(REJECTED, "Reposition denied: no position")
        here_lla = math.isfinite(lat) and math.isfinite(lon)
        target = geodetic_to_local(
            lat if here_lla else self.origin[0],
            lon if here_lla else self.origin[1],
            alt_amsl if math.isfinite(alt_amsl) else self.origin[2],
            self.origin,
        )
        if not here_lla:
            target[0] = target[1] = math.nan
        if not math.isfinite(alt_amsl):
            target[2] = math.nan
        self._leave_failsafe()
        self._choose(Px4Mode.LOITER)
        self.nav.goto(st, target, yaw_enu, speed if math.isfinite(speed) and speed > 0 else None)
        return _accept()

    def terminate(self) -> Outcome:
        """Flight termination: motors off at once, wherever the vehicle is."""
        if self.armed:
            self._disarmed(False, Severity.EMERGENCY, "Flight termination: motors off")
        return _accept()

    def set_mission(self, items: list[MissionItem]) -> None:
        """A new mission plan."""
        self.nav.set_mission(items)

    def set_mission_current(self, seq: int, st: VehicleState) -> Outcome:
        """Make item `seq` the current one (flown next, now if in AUTO.MISSION)."""
        if not 0 <= seq < len(self.nav.mission):
            return self._refuse(DENIED, f"Mission item {seq} does not exist")
        self.nav.mission_seq = seq
        if self.mode == Px4Mode.MISSION and self.armed:
            self.nav.start_mission(st, seq)
        return _accept()

    # -- the tick -----------------------------------------------------------------------

    def _leave_failsafe(self) -> None:
        self.failsafe.clear()

    def _fail(self, st: VehicleState, why: Failsafe) -> None:
        self.failsafe.start(why, st.time)
        self._enter(Px4Mode.LOITER)
        self.nav.hold(st)  # level, without a position
        level = "" if st.position_ok else " level at this height"
        self._say(Severity.CRITICAL, f"Failsafe: {why.value}, holding{level}")

    def _watch_position(self, st: VehicleState, flying: bool) -> None:
        """COM_POSCTL_NAVL when the position estimate goes; a hold again when it is back."""
        if st.position_ok:
            if self._position_lost:
                self._position_lost = False
                self._say(Severity.INFO, "Position estimate back")
                if self.failsafe.active == Failsafe.POSITION_LOSS:
                    self._leave_failsafe()
                    self.nav.hold(st)
            return
        if self._position_lost or not flying:
            return
        self._position_lost = True
        act = PositionLossAction(self.params.position_loss_action)
        if act == PositionLossAction.RC and st.rc_ok:
            self.release(st, "position estimate lost")
        elif act == PositionLossAction.ALTITUDE and self.mode != Px4Mode.LAND:
            self._fail(st, Failsafe.POSITION_LOSS)
        else:
            self._say(Severity.CRITICAL, "Failsafe: position estimate lost, landing level")
            self.land(st)

    def _act(self, alarm: Alarm | None, st: VehicleState) -> None:
        """Announce a watcher's alarm and make its response."""
        if alarm is None:
            return
        self._say(alarm.severity, alarm.text)
        if alarm.response == Response.RETURN:
            self.rtl(st)
        elif alarm.response == Response.LAND:
            self.land(st)
        elif alarm.response == Response.MOTORS_OFF:
            self.disarm(st, force=True, why="failsafe")

    def _watch(self, st: VehicleState) -> None:
        """The watchers, in PX4's order: battery, geofence, offboard loss, landing."""
        p = self.params
        flying = self.armed and not st.landed
        self._act(self.battery.update(st.battery.remaining, p, flying, self.mode), st)
        if not st.landed:
            self._act(self.fence.update(st.pos_enu - self.home_enu, p, self.mode), st)
        self._watch_position(st, flying)
        if not self.armed:
            return  # handed over to the R/C pilot
        if self.mode == Px4Mode.OFFBOARD and not self.offboard_fresh(st.time):
            self._fail(st, Failsafe.OFFBOARD_LOSS)
        why = self.failsafe.active
        if why is not None and self.failsafe.action_due(st.time, p.failsafe_hold_time):
            self._act(failsafe_alarm(why, p), st)
        touched_down, disarm = self.landing.update(st, p)
        if touched_down:
            self._say(Severity.INFO, "Landing detected")
        if disarm is not None:
            self.disarm(st, why=disarm)

    def update(self, st: VehicleState) -> tuple[bool, np.ndarray]:
        """Once per tick: watch the failsafes and return (motors on, setpoint to fly)."""
        if self.armed:
            self._watch(st)
        if self.armed and self.mode == Px4Mode.OFFBOARD and self._offboard_sp is not None:
            sp = self._offboard_sp
        else:
            sp = self.nav.update(st)
        for ev in self.nav.events:
            if ev.kind == NavEventKind.TAKEOFF_DONE and self.mode == Px4Mode.TAKEOFF:
                self._say(Severity.INFO, "Takeoff complete")
                self._choose(Px4Mode.LOITER)
            elif ev.kind == NavEventKind.MISSION_DONE:
                self._say(Severity.INFO, "Mission finished")
                if self.mode == Px4Mode.MISSION:
                    self._choose(Px4Mode.LOITER)
            elif ev.kind == NavEventKind.SKIPPED:
                self._say(
                    Severity.WARNING, f"Mission item {ev.seq}: command not supported, skipped"
                )
            elif ev.kind in REPORTED:
                self.events.append(Event(Severity.INFO, "", REPORTED[ev.kind], ev.seq))
        self.nav.events.clear()
        return self.armed, sp

    def landed_state(self, st: VehicleState) -> LandedState:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        phase = self.nav.phase
        if self.armed and phase == TaskKind.CLIMB and self.mode != Px4Mode.RTL:
            return LandedState.TAKEOFF  # a take-off's (a return's climb is in the air: PX4)
        if st.landed or not (self.armed or st.pilot):
            return LandedState.ON_GROUND
        if not self.armed:  # its R/C pilot flies it (let go to, or motors he started)
            return LandedState.IN_AIR
        if phase == TaskKind.DESCEND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def system_status(self) -> int:
        """MAV_STATE for HEARTBEAT: standby, active, or critical in a failsafe."""
        if not self.armed:
            return mavlink.MAV_STATE_STANDBY
        if self.failsafe.active is not None or self.battery.level >= BatteryLevel.CRITICAL:
            return mavlink.MAV_STATE_CRITICAL
        return mavlink.MAV_STATE_ACTIVE
