"""The commander (PX4's): flight modes, arming and its checks, failsafes, and which setpoint
the vehicle flies, offboard or from the navigator.

Every request (arm, a mode, take-off, land, ...) returns an `Outcome`: a MAVLink result and,
when refused, the reason, which the endpoint sends as COMMAND_ACK and STATUSTEXT
(`autopilot.outcomes`). The arm state is `autopilot.arming`'s state machine: the requests
here decide when it moves, its transition function is the one place it does; the mode is
`autopilot.modes`' `ModeIntention`. `update` runs once per endpoint tick on the vehicle's
state: the watchers (`autopilot.failsafes`: the battery, the geofence, the position
estimate, the offboard setpoints' age, COM_OF_LOSS_T, and the landing) say what happened,
`autopilot.failsafe_actions` acts through the requests here, and `update` returns whether
the motors should run and the setpoint to fly. No MAVLink encoding here; time is the
vehicle's clock.

Failsafe on offboard loss: hold (AUTO.LOITER) for COM_FAIL_ACT_T, then COM_OBL_RC_ACT
(default: land). PX4's default action is position mode, which needs R/C; this vehicle has
none, so holding is the closest and the landing follows (docs/px4-compat.md). On losing the
position estimate in flight (`VehicleState.position_ok`), COM_POSCTL_NAVL: level at the
current height then land, land level at once, or hand over to the R/C pilot (the bridge's
`release`); modes that need a position are refused until it is back. The tasks of the auto
modes are `autopilot.navigator`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.arming import ArmState, ArmStateMachine
from autopilot.failsafe_actions import FailsafeActions
from autopilot.failsafes import BatteryLevel, BatteryWatch, FailsafeTimer, FenceWatch, LandingWatch
from autopilot.mission import MissionItem
from autopilot.modes import NO_ARMING_MODES, NO_RC_MODES, PLAN_MODES, POSITION_MODES, ModeIntention
from autopilot.navigator import NavEventKind, Navigator, TaskKind
from autopilot.outcomes import DENIED, REJECTED, Event, EventKind, Outcome, accepted
from autopilot.vehicle_backend import VehicleState
from common.frames import geodetic_to_local
from common.mavlink.dialect import LandedState, Severity, mavlink
from common.mavlink.px4 import Px4Mode
from sim.gains import CommanderParams
from sim.setpoint import as_setpoint, copy_setpoint

__all__ = ["Commander"]

REPORTED = {NavEventKind.REACHED: EventKind.REACHED, NavEventKind.CURRENT: EventKind.CURRENT}
"""Navigator events the endpoint turns into mission messages."""


@dataclass
class Commander:
    """Modes, arming and failsafes of one vehicle."""

    params: CommanderParams
    origin: tuple[float, float, float]
    arming: ArmStateMachine = field(default_factory=ArmStateMachine)
    home_enu: np.ndarray = field(default_factory=lambda: np.zeros(3))
    events: list[Event] = field(default_factory=list)
    failsafe: FailsafeTimer = field(default_factory=FailsafeTimer)
    battery: BatteryWatch = field(default_factory=BatteryWatch)
    fence: FenceWatch = field(default_factory=FenceWatch)
    landing: LandingWatch = field(default_factory=LandingWatch)
    _offboard_sp: np.ndarray | None = None
    _offboard_time: float = -math.inf
    _takeoff_height: float = 2.5  # above home, for a take-off started on arming
    nav: Navigator = field(init=False)
    modes: ModeIntention = field(init=False)
    actions: FailsafeActions = field(init=False)

    def __post_init__(self) -> None:
        self.nav = Navigator(self.params, self.origin)
        self.modes = ModeIntention(Px4Mode.POSCTL, self.say)
        self.actions = FailsafeActions(self)

    @property
    def mode(self) -> Px4Mode:
        """The flight mode now."""
        return self.modes.mode

    @property
    def armed(self) -> bool:
        """The commander flies the vehicle (the arm state is ARMED)."""
        return self.arming.state is ArmState.ARMED

    @property
    def released(self) -> bool:
        """The last disarm was a hand-over to the R/C pilot, not a motor stop (RELEASED)."""
        return self.arming.state is ArmState.RELEASED

    def set_params(self, params: CommanderParams) -> None:
        """New commander parameters (take effect at once)."""
        self.params = params
        self.nav.params = params

    def say(self, severity: Severity, text: str) -> None:
        """Announce `text` (a STATUSTEXT)."""
        self.events.append(Event(severity, text))

    def _refuse(self, result: int, text: str) -> Outcome:
        self.say(Severity.CRITICAL, text)
        return Outcome(result, text)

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
        """Arm the motors (checks first, unless forced); armed already, nothing changes."""
        if not force and not self.armed and (problem := self._arm_problem(st)):
            return self._refuse(REJECTED, f"Arming denied: {problem}")
        text = "Armed" + (" (forced)" if force else "")
        if not self.arming.transition(ArmState.ARMED, text):
            return accepted()  # armed already: nothing changes
        self.actions.armed()
        self.landing.armed(st.time)
        if st.landed:  # a take-over in the air keeps home where the flight began
            self.home_enu = st.pos_enu.copy()
            self.nav.home = self.home_enu
        self.say(Severity.INFO, text)
        if not st.landed:  # taken over (forced): it holds where it is, whatever was pending
            if self.mode in PLAN_MODES:
                self.modes.enter(Px4Mode.LOITER)
            self.nav.hold(st)
        elif self.mode == Px4Mode.TAKEOFF:
            self.nav.takeoff(st, self.home_enu[2] + self._takeoff_height)
        elif self.mode == Px4Mode.MISSION:
            self.nav.start_mission(st)
        else:
            self.nav.hold(st)
        return accepted()

    def disarm(self, st: VehicleState, force: bool = False, why: str = "") -> Outcome:
        """Stop the motors; refused in the air unless forced (then it is a kill)."""
        if not self.armed:
            return accepted()
        if not force and not st.landed:
            return self._refuse(DENIED, "Disarming denied: not landed")
        text = "Disarmed" + (f": {why}" if why else "")
        if force and not st.landed:
            self._disarmed(ArmState.DISARMED, Severity.CRITICAL, "Killed in flight: motors off")
        else:
            self._disarmed(ArmState.DISARMED, Severity.INFO, text)
        return accepted()

    def _disarmed(self, to: ArmState, severity: Severity, text: str) -> None:
        """No longer armed here (`to`: DISARMED for a disarm, a kill, a termination;
        RELEASED for a release), said with `text`: nothing left to fly, no failsafe, the
        mode after disarming (no take-off, offboard stream or mission left pending for the
        next arm)."""
        if not self.arming.transition(to, text):
            return
        self.nav.clear()
        self.say(severity, text)
        self._leave_failsafe()
        self.modes.disarmed()

    def release(self, st: VehicleState, why: str) -> None:
        """The vehicle let go (an arm that came to nothing, or control handed to the R/C
        pilot): disarmed here without stopping any motor; commanding again takes a new arm."""
        if not self.armed:
            return
        if st.armed:  # the motors turn: the pilot flies
            self._disarmed(
                ArmState.RELEASED,
                Severity.CRITICAL,
                f"Released to the R/C pilot: {why}; arm to take over",
            )
        else:
            self._disarmed(ArmState.RELEASED, Severity.WARNING, f"Disarmed: {why}")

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
                self.say(Severity.INFO, "Using minimum takeoff altitude")
            height = minimum
        self._takeoff_height = height
        self._leave_failsafe()
        self.modes.enter(Px4Mode.TAKEOFF)
        if self.armed:
            self.nav.takeoff(st, self.home_enu[2] + height)
        return accepted()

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
            self.modes.choose(mode)
            return accepted()
        if mode == Px4Mode.TAKEOFF:
            return self.takeoff(st)
        if mode == Px4Mode.MISSION:
            if not self.nav.mission:
                return self._refuse(REJECTED, "Switching to AUTO.MISSION denied: no mission")
            self._leave_failsafe()
            self.modes.choose(mode)
            if self.armed:
                self.nav.start_mission(st)
            return accepted()
        if mode == Px4Mode.LAND:
            return self.land(st)
        if mode == Px4Mode.RTL:
            return self.rtl(st)
        self._leave_failsafe()
        self.modes.choose(mode)  # POSCTL, LOITER: hold here
        self.nav.hold(st)
        return accepted()

    def land(self, st: VehicleState) -> Outcome:
        """Land where the vehicle is."""
        self._leave_failsafe()
        self.modes.enter(Px4Mode.LAND)
        if self.armed:
            self.nav.land(st)
        return accepted()

    def rtl(self, st: VehicleState) -> Outcome:
        """Return home and land."""
        if not self.armed:
            return self._refuse(REJECTED, "Return denied: not armed")
        if not st.position_ok:
            return self._refuse(REJECTED, "Return denied: no position")
        self._leave_failsafe()
        self.modes.enter(Px4Mode.RTL)
        self.nav.rtl(st, self.home_enu)
        return accepted()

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
        self.modes.choose(Px4Mode.LOITER)
        self.nav.goto(st, target, yaw_enu, speed if math.isfinite(speed) and speed > 0 else None)
        return accepted()

    def terminate(self) -> Outcome:
        """Flight termination: motors off at once, wherever the vehicle is."""
        if self.armed:
            self._disarmed(ArmState.DISARMED, Severity.EMERGENCY, "Flight termination: motors off")
        return accepted()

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
        return accepted()

    # -- the tick -----------------------------------------------------------------------

    def _leave_failsafe(self) -> None:
        self.failsafe.clear()

    def update(self, st: VehicleState) -> tuple[bool, np.ndarray]:
        """Once per tick: watch the failsafes and return (motors on, setpoint to fly)."""
        if self.armed:
            self.actions.update(st)
        if self.armed and self.mode == Px4Mode.OFFBOARD and self._offboard_sp is not None:
            sp = self._offboard_sp
        else:
            sp = self.nav.update(st)
        for ev in self.nav.events:
            if ev.kind == NavEventKind.TAKEOFF_DONE and self.mode == Px4Mode.TAKEOFF:
                self.say(Severity.INFO, "Takeoff complete")
                self.modes.choose(Px4Mode.LOITER)
            elif ev.kind == NavEventKind.MISSION_DONE:
                self.say(Severity.INFO, "Mission finished")
                if self.mode == Px4Mode.MISSION:
                    self.modes.choose(Px4Mode.LOITER)
            elif ev.kind == NavEventKind.SKIPPED:
                self.say(Severity.WARNING, f"Mission item {ev.seq}: command not supported, skipped")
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
