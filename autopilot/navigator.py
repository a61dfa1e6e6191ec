"""The auto modes' navigation (PX4's navigator): take-off, hold, reposition, land, return,
and missions, as a queue of small tasks that each produce setpoints for the onboard loops.

A task is a hold (at a point, for a time or forever), a move (a straight line with a
trapezoidal speed profile, `common.motion.LineMove`, giving position, velocity and acceleration
feed-forward) or a descent (hold x-y, sink at the landing speed until landed). A mode is a
sequence of tasks; a mission item expands into a few. World ENU inside, like the vehicle.
Driven by `autopilot.commander` once per endpoint tick.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from autopilot.mission import NAV_COMMANDS, MissionItem, item_target_enu
from autopilot.vehicle_backend import VehicleState
from common.frames import yaw_ned_to_enu
from common.mavlink.dialect import mavlink
from common.motion import LineMove
from sim.gains import CommanderParams
from sim.setpoint import local_setpoint

__all__ = ["NavEvent", "NavEventKind", "Navigator", "TaskKind"]

SETTLE_TIMEOUT = 5.0
"""A move counts as done this long after its profile ends, even if not within its radius."""
CLIMB_RADIUS = 0.3
"""A climb is done within this distance of its height [m]."""


class NavEventKind(Enum):
    """What the navigator reports."""

    REACHED = "reached"  # a mission item (`seq`)
    CURRENT = "current"  # the item now flown (`seq`)
    SKIPPED = "skipped"  # an item without a path that this vehicle does not do (`seq`)
    MISSION_DONE = "mission done"
    TAKEOFF_DONE = "take-off done"


class TaskKind(Enum):
    """What the vehicle is doing in the current task (the landed state follows from it)."""

    HOLD = "hold"
    MOVE = "move"
    CLIMB = "climb"
    DESCEND = "descend"


@dataclass(frozen=True)
class NavEvent:
    """Something the navigator reports, with the mission item it is about."""

    kind: NavEventKind
    seq: int = -1


class _Task:
    kind = TaskKind.HOLD

    def setpoint(self, st: VehicleState) -> np.ndarray:
        raise NotImplementedError

    def finished(self, st: VehicleState) -> bool:
        raise NotImplementedError


@dataclass
class _Hold(_Task):
    pos: np.ndarray  # x, y NaN: level, no horizontal control (no position estimate)
    yaw: float
    until: float = math.inf  # vehicle time at which the hold ends

    def setpoint(self, st: VehicleState) -> np.ndarray:
        level = math.nan if math.isnan(self.pos[0]) else 0.0
        return local_setpoint(pos=self.pos, vel=(level, level, 0.0), yaw=self.yaw)

    def finished(self, st: VehicleState) -> bool:
        return st.time >= self.until


@dataclass
class _Move(_Task):
    move: LineMove
    t0: float
    yaw: float
    radius: float
    kind: TaskKind = TaskKind.MOVE

    def setpoint(self, st: VehicleState) -> np.ndarray:
        s = self.move.sample(st.time - self.t0)
        return local_setpoint(pos=s.pos, vel=s.vel, acc=s.acc, yaw=self.yaw)

    def finished(self, st: VehicleState) -> bool:
        elapsed = st.time - self.t0 - self.move.duration
        if elapsed < 0:
            return False
        near = float(np.linalg.norm(st.pos_enu - np.asarray(self.move.end))) <= self.radius
        return near or elapsed > SETTLE_TIMEOUT


@dataclass
class _Descend(_Task):
    xy: np.ndarray
    yaw: float
    speed: float
    kind: TaskKind = TaskKind.DESCEND

    def setpoint(self, st: VehicleState) -> np.ndarray:
        level = math.nan if math.isnan(self.xy[0]) else 0.0
        return local_setpoint(
            pos=(self.xy[0], self.xy[1], math.nan), vel=(level, level, -self.speed), yaw=self.yaw
        )

    def finished(self, st: VehicleState) -> bool:
        return st.landed


@dataclass
class _Pending(_Task):
    """A move planned from where the vehicle will be when the task begins."""

    purpose: str
    start_pos: np.ndarray
    end: np.ndarray
    yaw: float
    radius: float | None = None
    kind: TaskKind = TaskKind.MOVE

    def start(self, nav: Navigator, st: VehicleState) -> _Move:
        radius = self.radius or nav.params.acceptance_radius
        return nav.line(st, st.pos_enu.copy(), self.end, nav.cruise, self.yaw, radius)


@dataclass
class _TimedHold(_Task):
    """A hold whose clock starts when the task begins."""

    pos: np.ndarray
    yaw: float
    seconds: float

    def start(self, nav: Navigator, st: VehicleState) -> _Hold:
        return _Hold(self.pos, self.yaw, st.time + self.seconds)


@dataclass
class Navigator:
    """Task queue of the current auto mode, and the mission being flown."""

    params: CommanderParams
    origin: tuple[float, float, float]  # lat, lon, alt AMSL of the local origin
    tasks: deque = field(default_factory=deque)
    mission: list[MissionItem] = field(default_factory=list)
    mission_seq: int = 0
    in_mission: bool = False
    mission_state: int = mavlink.MISSION_STATE_NO_MISSION
    speed: float | None = None  # DO_CHANGE_SPEED override [m/s]
    home: np.ndarray = field(default_factory=lambda: np.zeros(3))
    events: list[NavEvent] = field(default_factory=list)
    _last: np.ndarray | None = None  # last setpoint given

    # -- building blocks ----------------------------------------------------------------

    @property
    def cruise(self) -> float:
        """Speed of moves [m/s]: the mission's DO_CHANGE_SPEED, else MPC_XY_CRUISE."""
        return self.speed if self.speed else self.params.cruise_speed

    def line(
        self,
        st: VehicleState,
        start: np.ndarray,
        end: np.ndarray,
        speed: float,
        yaw: float,
        radius: float,
    ) -> _Move:
        """A move from `start` to `end` beginning now."""
        return _Move(LineMove(start, end, speed, self.params.auto_accel), st.time, yaw, radius)

    def _queue_climb(
        self, st: VehicleState, start: np.ndarray, height: float, yaw: float
    ) -> np.ndarray:
        end = np.array([start[0], start[1], height])
        self.tasks.append(self.line(st, start, end, self.params.takeoff_speed, yaw, CLIMB_RADIUS))
        self.tasks[-1].kind = TaskKind.CLIMB
        return end

    # -- modes --------------------------------------------------------------------------

    def clear(self) -> None:
        """Drop every task and leave the mission (paused, if it was being flown)."""
        self.tasks.clear()
        if self.in_mission:
            self.mission_state = mavlink.MISSION_STATE_PAUSED
        self.in_mission = False

    def hold(
        self, st: VehicleState, pos: np.ndarray | None = None, yaw: float | None = None
    ) -> None:
        """Hold at `pos` (default: where the vehicle is) and heading `yaw` (default: current);
        without a position estimate (`st.position_ok` false), level at the current height."""
        self.clear()
        p = st.pos_enu.copy() if pos is None else np.asarray(pos, dtype=float)
        if not st.position_ok:
            p[:2] = math.nan
        self.tasks.append(_Hold(p, st.euler_enu[2] if yaw is None else yaw))

    def takeoff(self, st: VehicleState, height: float) -> None:
        """Climb straight up to `height` [m, local z], then hold there."""
        self.clear()
        yaw = st.euler_enu[2]
        end = self._queue_climb(st, st.pos_enu.copy(), height, yaw)
        self.tasks.append(_Hold(end, yaw))

    def goto(
        self,
        st: VehicleState,
        target: np.ndarray,
        yaw: float | None = None,
        speed: float | None = None,
    ) -> None:
        """Fly a straight line to `target` (NaN components: keep), then hold there."""
        self.clear()
        start = st.pos_enu.copy()
        end = np.where(np.isfinite(target), target, start)
        y = st.euler_enu[2] if yaw is None or not math.isfinite(yaw) else yaw
        self.tasks.append(
            self.line(st, start, end, speed or self.cruise, y, self.params.acceptance_radius)
        )
        self.tasks.append(_Hold(end, y))

    def land(self, st: VehicleState) -> None:
        """Descend where the vehicle is until it lands (level, without a position estimate)."""
        self.clear()
        xy = st.pos_enu[:2].copy() if st.position_ok else np.full(2, math.nan)
        self.tasks.append(_Descend(xy, st.euler_enu[2], self.params.land_speed))

    def rtl(self, st: VehicleState, home: np.ndarray) -> None:
        """Climb to the return height (if lower), fly home, land."""
        self.clear()
        self._queue_rtl(st, home)

    def _queue_rtl(self, st: VehicleState, home: np.ndarray) -> None:
        yaw = st.euler_enu[2]
        here = st.pos_enu.copy()
        height = max(here[2], home[2] + self.params.return_altitude)
        if height - here[2] > CLIMB_RADIUS:
            here = self._queue_climb(st, here, height, yaw)
        above_home = np.array([home[0], home[1], height])
        if np.linalg.norm(above_home[:2] - here[:2]) > self.params.acceptance_radius:
            self.tasks.append(_Pending("return", here, above_home, yaw))
        self.tasks.append(_Descend(home[:2].copy(), yaw, self.params.land_speed))

    # -- missions -----------------------------------------------------------------------

    def set_mission(self, items: list[MissionItem]) -> None:
        """A new plan (the current item goes back to 0)."""
        self.mission = list(items)
        self.mission_seq = 0
        self.mission_state = (
            mavlink.MISSION_STATE_NOT_STARTED if items else mavlink.MISSION_STATE_NO_MISSION
        )
        if self.in_mission:
            self.tasks.clear()
            self.in_mission = False

    def start_mission(self, st: VehicleState, seq: int | None = None) -> bool:
        """Fly the mission from `seq` (default: the current item); False if there is none."""
        if not self.mission:
            return False
        self.clear()
        self.in_mission = True
        self.mission_state = mavlink.MISSION_STATE_ACTIVE
        if seq is not None:
            self.mission_seq = seq
        self.mission_seq = min(self.mission_seq, len(self.mission) - 1)
        self._expand(st)
        return True

    def _home_alt(self, home: np.ndarray) -> float:
        return self.origin[2] + float(home[2])

    def _expand(self, st: VehicleState) -> None:
        """Turn the current mission item into tasks (DO items act at once and are skipped)."""
        while self.mission_seq < len(self.mission):
            item = self.mission[self.mission_seq]
            self.events.append(NavEvent(NavEventKind.CURRENT, self.mission_seq))
            if item.command not in NAV_COMMANDS:  # acts at once (or is skipped), no path
                if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0:
                    self.speed = float(item.param2)
                elif item.command != mavlink.MAV_CMD_DO_CHANGE_SPEED:
                    self.events.append(NavEvent(NavEventKind.SKIPPED, self.mission_seq))
                self.events.append(NavEvent(NavEventKind.REACHED, self.mission_seq))
                self.mission_seq += 1
                continue
            self._queue_item(st, item)
            return
        self.in_mission = False
        self.mission_seq = len(self.mission) - 1
        self.mission_state = mavlink.MISSION_STATE_COMPLETE
        self.events.append(NavEvent(NavEventKind.MISSION_DONE))
        if not st.landed:
            self.tasks.append(_Hold(st.pos_enu.copy(), st.euler_enu[2]))

    def _queue_item(self, st: VehicleState, item: MissionItem) -> None:
        home = self.home
        yaw = st.euler_enu[2]
        if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._queue_rtl(st, home)
            return
        target = item_target_enu(item, self.origin, self._home_alt(home))
        here = st.pos_enu.copy()
        end = np.where(np.isfinite(target), target, here)
        if item.command == mavlink.MAV_CMD_NAV_WAYPOINT and math.isfinite(item.param4):
            yaw = yaw_ned_to_enu(math.radians(item.param4))
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._queue_climb(st, here, max(end[2], home[2] + self.params.takeoff_altitude), yaw)
            return
        if st.landed:  # a waypoint from the ground: take off to its height first
            here = self._queue_climb(st, here, max(end[2], home[2] + 1.0), yaw)
        if item.command == mavlink.MAV_CMD_NAV_LAND:
            over = np.array([end[0], end[1], here[2]])
            if np.linalg.norm(over[:2] - here[:2]) > self.params.acceptance_radius:
                self.tasks.append(_Pending("waypoint", here, over, yaw))
            self.tasks.append(_Descend(over[:2], yaw, self.params.land_speed))
            return
        radius = (
            item.param2
            if (item.command == mavlink.MAV_CMD_NAV_WAYPOINT and item.param2 > 0)
            else self.params.acceptance_radius
        )
        self.tasks.append(_Pending("waypoint", here, end, yaw, radius))
        if item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            self.tasks.append(_Hold(end, yaw))
        elif (
            item.command in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME)
            and item.param1 > 0
        ):
            self.tasks.append(_TimedHold(end, yaw, float(item.param1)))

    # -- stepping -----------------------------------------------------------------------

    def update(self, st: VehicleState) -> np.ndarray:
        """The setpoint for now; advances through finished tasks and mission items."""
        while True:
            if not self.tasks:
                if self.in_mission:
                    self.events.append(NavEvent(NavEventKind.REACHED, self.mission_seq))
                    self.mission_seq += 1
                    self._expand(st)
                    if self.tasks:
                        continue
                if self._last is None or not self.tasks:
                    self.tasks.append(_Hold(st.pos_enu.copy(), st.euler_enu[2]))
            task = self.tasks[0]
            if isinstance(task, _Pending | _TimedHold):  # planned from here and now
                self.tasks[0] = task.start(self, st)
                task = self.tasks[0]
            if task.finished(st) and len(self.tasks) + int(self.in_mission) > 1:
                finished = self.tasks.popleft()
                if finished.kind == TaskKind.CLIMB and not self.in_mission:
                    self.events.append(NavEvent(NavEventKind.TAKEOFF_DONE))
                continue
            self._last = task.setpoint(st)
            return self._last

    @property
    def phase(self) -> TaskKind:
        """The kind of task being flown."""
        return self.tasks[0].kind if self.tasks else TaskKind.HOLD
