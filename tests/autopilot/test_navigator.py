"""The navigator (the auto modes' tasks) on a vehicle that tracks every setpoint exactly:
take-off, hold, go-to, land, return, and missions item by item, with what it reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.mission import MissionItem
from autopilot.navigator import CLIMB_RADIUS, NavEventKind, Navigator, TaskKind
from common.frames import local_to_geodetic
from common.mavlink.dialect import mavlink
from sim.gains import CommanderParams
from tests.autopilot.conftest import vehicle_state

ORIGIN = (31.0, 121.0, 5.0)
M = mavlink
DT = 0.05


class Tracker:
    """A vehicle that is where the navigator's last setpoint said (a descent lands at 0)."""

    def __init__(self, nav: Navigator, pos=(0.0, 0.0, 0.0), landed: bool = True) -> None:
        self.nav = nav
        self.t = 0.0
        self.pos = np.array(pos, dtype=float)
        self.landed = landed
        self.events: list = []
        self.phases: list[TaskKind] = []

    def state(self):
        return vehicle_state(self.t, self.pos, self.landed)

    def fly(self, seconds: float) -> np.ndarray:
        """Follow the setpoints for `seconds`; the last setpoint."""
        end = self.t + seconds
        sp = None
        while self.t < end - 1e-9:
            sp = self.nav.update(self.state())[0]
            self.events += self.nav.events
            self.nav.events.clear()
            self.phases.append(self.nav.phase)
            for i in range(3):
                if math.isfinite(sp["pos"][i]):
                    self.pos[i] = sp["pos"][i]
                elif math.isfinite(sp["vel"][i]):
                    self.pos[i] += sp["vel"][i] * DT
            if self.pos[2] <= 0.0:
                self.pos[2] = 0.0
                self.landed = self.nav.phase == TaskKind.DESCEND or self.landed
            else:
                self.landed = False
            self.t += DT
        return sp

    def kinds(self) -> list[NavEventKind]:
        return [e.kind for e in self.events]


def navigator() -> Navigator:
    return Navigator(CommanderParams(), ORIGIN)


def test_take_off_climbs_at_its_speed_then_holds():
    nav = navigator()
    v = Tracker(nav)
    nav.takeoff(v.state(), 2.5)
    sp = v.fly(1.5)  # past the 1 s of acceleration (MPC_ACC_HOR)
    assert nav.phase == TaskKind.CLIMB
    assert 0.0 < v.pos[2] < 2.5 and sp["vel"][2] == pytest.approx(nav.params.takeoff_speed)
    v.fly(5.0)
    assert NavEventKind.TAKEOFF_DONE in v.kinds()
    assert nav.phase == TaskKind.HOLD
    assert abs(v.pos[2] - 2.5) <= CLIMB_RADIUS


def test_goto_keeps_the_coordinates_it_is_not_given():
    nav = navigator()
    v = Tracker(nav, (1.0, 2.0, 3.0), landed=False)
    nav.goto(v.state(), np.array([5.0, math.nan, math.nan]))
    v.fly(10.0)
    assert v.pos == pytest.approx([5.0, 2.0, 3.0])
    assert nav.phase == TaskKind.HOLD


def test_land_descends_where_it_is_until_landed():
    nav = navigator()
    v = Tracker(nav, (3.0, -1.0, 2.0), landed=False)
    nav.land(v.state())
    sp = v.fly(0.5)
    assert nav.phase == TaskKind.DESCEND
    assert math.isnan(sp["pos"][2]) and sp["vel"][2] == pytest.approx(-nav.params.land_speed)
    assert sp["pos"][0] == 3.0 and sp["pos"][1] == -1.0
    v.fly(10.0)
    assert v.landed and v.pos[2] == 0.0


def test_return_climbs_to_the_return_height_flies_home_and_lands():
    nav = navigator()
    v = Tracker(nav, (20.0, 10.0, 3.0), landed=False)
    nav.rtl(v.state(), home=np.zeros(3))
    v.fly(0.5)
    assert nav.phase == TaskKind.CLIMB  # 3 m is below RTL_RETURN_ALT
    v.fly(60.0)
    assert TaskKind.MOVE in v.phases and TaskKind.DESCEND in v.phases
    assert v.landed and np.hypot(v.pos[0], v.pos[1]) < nav.params.acceptance_radius


def item(seq: int, command: int, x=0.0, y=0.0, z=3.0, p1=0.0, p2=0.0) -> MissionItem:
    lat, lon, _ = local_to_geodetic((x, y, 0.0), ORIGIN)
    xi, yi = (round(lat * 1e7), round(lon * 1e7)) if (x or y) else (0, 0)
    return MissionItem(
        seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, p1, p2, 0.0, math.nan, xi, yi, z
    )


def test_a_mission_flies_item_by_item_and_reports_each():
    nav = navigator()
    nav.home = np.zeros(3)
    nav.set_mission(
        [
            item(0, M.MAV_CMD_NAV_TAKEOFF, z=3.0),
            item(1, M.MAV_CMD_DO_CHANGE_SPEED, p2=1.0),
            item(2, M.MAV_CMD_NAV_WAYPOINT, x=6.0, z=3.0, p1=2.0),
            item(3, M.MAV_CMD_DO_DIGICAM_CONTROL),  # no path: skipped with a warning
            item(4, M.MAV_CMD_NAV_LAND, x=6.0, y=4.0, z=0.0),
        ]
    )
    assert nav.mission_state == M.MISSION_STATE_NOT_STARTED
    v = Tracker(nav)
    assert nav.start_mission(v.state())
    v.fly(90.0)
    reached = [e.seq for e in v.events if e.kind == NavEventKind.REACHED]
    assert reached == [0, 1, 2, 3, 4]
    assert [e.seq for e in v.events if e.kind == NavEventKind.SKIPPED] == [3]
    assert NavEventKind.MISSION_DONE in v.kinds()
    assert nav.cruise == 1.0  # DO_CHANGE_SPEED
    assert nav.mission_state == M.MISSION_STATE_COMPLETE
    assert v.landed and v.pos[:2] == pytest.approx([6.0, 4.0], abs=nav.params.acceptance_radius)


def test_clearing_a_mission_in_flight_pauses_it():
    nav = navigator()
    nav.set_mission([item(0, M.MAV_CMD_NAV_WAYPOINT, x=30.0, z=3.0)])
    v = Tracker(nav, (0.0, 0.0, 3.0), landed=False)
    nav.start_mission(v.state())
    v.fly(2.0)
    nav.hold(v.state())
    assert nav.mission_state == M.MISSION_STATE_PAUSED and not nav.in_mission
    here = v.pos.copy()
    v.fly(5.0)
    assert v.pos == pytest.approx(here)
