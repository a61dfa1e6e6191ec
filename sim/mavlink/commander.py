"""The commander (PX4's): flight modes, arming and its checks, failsafes, and which setpoint
the vehicle flies, offboard or from the navigator.

Every request (arm, a mode, take-off, land, ...) returns an `Outcome`: a MAVLink result and,
when refused, the reason, which the endpoint sends as COMMAND_ACK and STATUSTEXT. `update`
runs once per endpoint tick on the vehicle's state: it watches the offboard setpoints' age
(COM_OF_LOSS_T), the battery, the geofence and the landing, and returns whether the motors
should run and the setpoint to fly. No MAVLink encoding here; time is the vehicle's clock.

Failsafe on offboard loss: hold (AUTO.LOITER) for COM_FAIL_ACT_T, then COM_OBL_RC_ACT
(default: land). PX4's default action is position mode, which needs R/C; this vehicle has
none, so holding is the closest and the landing follows (docs/px4-compat.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from common.frames import geodetic_to_local
from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode
from sim.gains import CommanderParams
from sim.mavlink.backend import VehicleState
from sim.mavlink.mission import MissionItem
from sim.mavlink.navigator import Navigator
from sim.setpoint import SETPOINT_DTYPE

__all__ = ["Commander", "Event", "Outcome", "Severity"]

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED

NO_RC_MODES = {Px4Mode.MANUAL, Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.ACRO}


class Severity(IntEnum):
    """MAV_SEVERITY."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


@dataclass(frozen=True)
class Outcome:
    """A request's result (MAV_RESULT) and, if refused, why."""

    result: int
    reason: str = ""

    @property
    def ok(self) -> bool:
        """Accepted."""
        return self.result == ACCEPTED


@dataclass(frozen=True)
class Event:
    """A state change or refusal to announce (STATUSTEXT), or a mission report."""

    severity: Severity
    text: str
    kind: str = "text"  # "text", or the navigator's "reached" / "current"
    seq: int = -1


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
    failsafe: str | None = None
    events: list[Event] = field(default_factory=list)
    nav: Navigator = field(init=False)
    _offboard_sp: np.ndarray | None = None
    _offboard_time: float = -math.inf
    _failsafe_since: float = 0.0
    _failsafe_acted: bool = False
    _armed_at: float = 0.0
    _landed_since: float | None = None
    _flown: bool = False
    _battery_level: int = 0  # 0 ok, 1 warned, 2 critical, 3 emergency
    _fenced: bool = False
    _takeoff_height: float = 2.5  # above home, for a take-off started on arming

    def __post_init__(self) -> None:
        self.nav = Navigator(self.params, self.origin)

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
        if sp.dtype != SETPOINT_DTYPE:
            raise TypeError("expected a sim.setpoint record")
        self._offboard_sp = sp.copy()
        self._offboard_time = now

    def preflight_problem(self, st: VehicleState) -> str | None:
        """Why the vehicle may not arm or take off now (None: it may)."""
        if not st.estimator_ok:
            return "estimator not ready"
        if st.gps.fix_type < 3:
            return "no 3D GPS fix"
        if st.battery.remaining < self.params.battery_critical:
            return f"battery at {st.battery.remaining:.0%}"
        return None

    def arm(self, st: VehicleState, force: bool = False) -> Outcome:
        """Arm the motors (checks first, unless forced)."""
        if self.armed:
            return _accept()
        if not force:
            problem = self.preflight_problem(st)
            if problem is None and not st.landed:
                problem = "not landed"
            if (
                problem is None
                and self.mode == Px4Mode.OFFBOARD
                and not self.offboard_fresh(st.time)
            ):
                problem = "no offboard setpoints"
            if problem is None and self.mode == Px4Mode.MISSION and not self.nav.mission:
                problem = "no mission"
            if problem is None and self.mode in (Px4Mode.LAND, Px4Mode.RTL):
                problem = f"not in {self.mode.label}"
            if problem:
                return self._refuse(REJECTED, f"Arming denied: {problem}")
        self.armed = True
        self._armed_at = st.time
        self._flown = False
        self._landed_since = None
        self.home_enu = st.pos_enu.copy()
        self.nav.home = self.home_enu
        self._say(Severity.INFO, "Armed" + (" (forced)" if force else ""))
        if self.mode == Px4Mode.TAKEOFF:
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
        self.armed = False
        self.nav.clear()
        text = "Disarmed" + (f": {why}" if why else "")
        self._say(
            Severity.CRITICAL if force and not st.landed else Severity.INFO,
            text if not (force and not st.landed) else "Killed in flight: motors off",
        )
        return _accept()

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
        if mode == Px4Mode.OFFBOARD:
            if not self.offboard_fresh(st.time):
                return self._refuse(REJECTED, "Switching to Offboard is currently not available")
            self._leave_failsafe()
            self._enter(mode)
            return _accept()
        if mode == Px4Mode.TAKEOFF:
            return self.takeoff(st)
        if mode == Px4Mode.MISSION:
            if not self.nav.mission:
                return self._refuse(REJECTED, "Switching to AUTO.MISSION denied: no mission")
            self._leave_failsafe()
            self._enter(mode)
            if self.armed:
                self.nav.start_mission(st)
            return _accept()
        if mode == Px4Mode.LAND:
            return self.land(st)
        if mode == Px4Mode.RTL:
            return self.rtl(st)
        self._leave_failsafe()
        self._enter(mode)  # POSCTL, LOITER: hold here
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
        self._enter(Px4Mode.LOITER)
        self.nav.goto(st, target, yaw_enu, speed if math.isfinite(speed) and speed > 0 else None)
        return _accept()

    def terminate(self) -> Outcome:
        """Flight termination: motors off at once, wherever the vehicle is."""
        if self.armed:
            self.armed = False
            self.nav.clear()
            self._say(Severity.EMERGENCY, "Flight termination: motors off")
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
        self.failsafe = None

    def _fail(self, st: VehicleState, why: str) -> None:
        self.failsafe = why
        self._failsafe_since = st.time
        self._failsafe_acted = False
        self._enter(Px4Mode.LOITER)
        self.nav.hold(st)
        self._say(Severity.CRITICAL, f"Failsafe: {why}, holding")

    def _failsafe_action(self, st: VehicleState) -> None:
        self._failsafe_acted = True
        action = self.params.offboard_loss_action
        if action == 3:
            self._say(Severity.CRITICAL, "Failsafe: returning")
            self.rtl(st)
        elif action == 4:
            self._say(Severity.CRITICAL, "Failsafe: landing")
            self.land(st)
        elif action in (6, 7):
            self._say(Severity.EMERGENCY, "Failsafe: motors off")
            self.disarm(st, force=True, why="failsafe")
            self._leave_failsafe()
        # 0, 1, 2, 5: keep holding (without R/C, position, altitude and stabilized hold)

    def _watch_battery(self, st: VehicleState) -> None:
        p = self.params
        charge = st.battery.remaining
        level = (
            3
            if charge < p.battery_emergency
            else 2
            if charge < p.battery_critical
            else 1
            if charge < p.battery_warn
            else 0
        )
        if level <= self._battery_level:
            return
        self._battery_level = level
        flying = self.armed and not st.landed
        if level == 1:
            self._say(Severity.WARNING, f"Low battery: {charge:.0%} remaining")
        elif level == 2:
            self._say(Severity.CRITICAL, f"Critical battery: {charge:.0%}, returning")
            if flying and self.mode not in (Px4Mode.RTL, Px4Mode.LAND):
                self.rtl(st)
        else:
            self._say(Severity.EMERGENCY, f"Battery emergency: {charge:.0%}, landing")
            if flying and self.mode != Px4Mode.LAND:
                self.land(st)

    def _watch_fence(self, st: VehicleState) -> None:
        p = self.params
        offset = st.pos_enu - self.home_enu
        out = (p.geofence_radius > 0 and math.hypot(offset[0], offset[1]) > p.geofence_radius) or (
            p.geofence_height > 0 and offset[2] > p.geofence_height
        )
        if out and not self._fenced and self.mode not in (Px4Mode.RTL, Px4Mode.LAND):
            self._fenced = True
            self._say(Severity.CRITICAL, "Geofence breached: returning")
            self.rtl(st)
        elif not out:
            self._fenced = False

    def _watch_landing(self, st: VehicleState) -> None:
        p = self.params
        if not st.landed:
            self._flown = True
            self._landed_since = None
            return
        if self._landed_since is None:
            self._landed_since = st.time
            if self._flown:
                self._say(Severity.INFO, "Landing detected")
        if (
            self._flown
            and p.disarm_after_land > 0
            and st.time - self._landed_since >= p.disarm_after_land
        ):
            self.disarm(st, why="landed")
        elif (
            not self._flown
            and p.disarm_preflight > 0
            and st.time - self._armed_at >= p.disarm_preflight
        ):
            self.disarm(st, why=f"no take-off within {p.disarm_preflight:g} s")

    def update(self, st: VehicleState) -> tuple[bool, np.ndarray]:
        """Once per tick: watch the failsafes and return (motors on, setpoint to fly)."""
        if self.armed:
            self._watch_battery(st)
            if not st.landed:
                self._watch_fence(st)
            if self.mode == Px4Mode.OFFBOARD and not self.offboard_fresh(st.time):
                self._fail(st, "offboard setpoints lost")
            if (
                self.failsafe
                and not self._failsafe_acted
                and st.time - self._failsafe_since >= self.params.failsafe_hold_time
            ):
                self._failsafe_action(st)
            self._watch_landing(st)
        if self.armed and self.mode == Px4Mode.OFFBOARD and self._offboard_sp is not None:
            sp = self._offboard_sp
        else:
            sp = self.nav.update(st)
        for ev in self.nav.events:
            if ev.kind == "takeoff_done" and self.mode == Px4Mode.TAKEOFF:
                self._say(Severity.INFO, "Takeoff complete")
                self._enter(Px4Mode.LOITER)
            elif ev.kind == "mission_done":
                self._say(Severity.INFO, "Mission finished")
                if self.mode == Px4Mode.MISSION:
                    self._enter(Px4Mode.LOITER)
            elif ev.kind == "skipped":
                self._say(
                    Severity.WARNING, f"Mission item {ev.seq}: command not supported, skipped"
                )
            elif ev.kind in ("reached", "current"):
                self.events.append(Event(Severity.INFO, "", ev.kind, ev.seq))
        self.nav.events.clear()
        return self.armed, sp

    def landed_state(self, st: VehicleState) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        phase = self.nav.phase
        if self.armed and phase == "climb":
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if not self.armed or st.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if phase == "descend":
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def system_status(self) -> int:
        """MAV_STATE for HEARTBEAT: standby, active, or critical in a failsafe."""
        if not self.armed:
            return mavlink.MAV_STATE_STANDBY
        if self.failsafe or self._battery_level >= 2:
            return mavlink.MAV_STATE_CRITICAL
        return mavlink.MAV_STATE_ACTIVE
