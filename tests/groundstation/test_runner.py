"""The mission runner's other endings: an operator abort, the vehicle leaving offboard,
landing on its own or disarming in flight, a kill, a vehicle that will not arm or take off,
a mission's parameters flown and put back or refused; and the lockstep session it flies
on keeping to one core."""

import math
import os
import threading

import pytest

from common.mavlink.dialect import LandedState, mavlink
from common.mavlink.px4 import Px4Mode
from groundstation.flight.result import Outcome
from groundstation.flight.session import open_session
from groundstation.mission.runner import MissionRunner, Phase
from groundstation.mission.schema import parse_mission
from sim.gains import CommanderParams
from sim.params import BatteryParams, SimParams
from sim.server import ServerConfig
from tests.groundstation.runner_helpers import LONG


def runner_for(text: str, **sim):
    mission = parse_mission(text)
    session = open_session(None, math.inf, sim=ServerConfig(**sim))
    return mission, session


def set_mode_behind_its_back(session, mode: Px4Mode) -> None:
    """A SET_MODE from outside the runner (another ground station, or as a failsafe would)."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    session.link.send(mavlink.MAVLink_set_mode_message(1, flags, mode.custom_mode))


def test_an_operator_abort_holds_then_lands():
    mission, session = runner_for(LONG)
    try:
        runner = None

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and t > 10.0:
                runner.abort("stop now")

        runner = MissionRunner(mission, session, progress)
        result = runner.run()
        tel = session.link.telemetry
        assert result.outcome == Outcome.ABORTED and result.reason == "stop now"
        assert tel.landed == LandedState.ON_GROUND and not tel.armed
        assert result.checks == []  # an aborted flight is not checked
        assert not result.passed
    finally:
        session.close()


def test_the_vehicle_leaving_offboard_aborts_the_flight():
    mission, session = runner_for(LONG)
    try:
        runner = None
        sent = []

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and t > 5.0 and not sent:
                sent.append(1)  # someone else (another ground station) takes over
                set_mode_behind_its_back(session, Px4Mode.LOITER)

        runner = MissionRunner(mission, session, progress)
        result = runner.run()
        assert result.outcome == Outcome.ABORTED
        assert "left offboard" in result.reason and "AUTO.LOITER" in result.reason
        assert session.link.telemetry.landed == LandedState.ON_GROUND
    finally:
        session.close()


def test_a_vehicle_landing_on_its_own_is_not_held_by_the_abort():
    # a failsafe (offboard lost, the battery) lands the vehicle: the runner aborts, but a
    # LOITER from it would stop that landing for its hold, and leave it hovering if its own
    # land command then failed
    mission, session = runner_for(LONG)
    try:
        sent = []
        modes = []

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and t > 5.0 and not sent:
                sent.append(1)
                set_mode_behind_its_back(session, Px4Mode.LAND)
            if sent:
                modes.append(session.link.telemetry.mode)

        result = MissionRunner(mission, session, progress).run()
        assert result.outcome == Outcome.ABORTED and "AUTO.LAND" in result.reason
        assert session.link.telemetry.landed == LandedState.ON_GROUND
        assert Px4Mode.LAND in modes and Px4Mode.LOITER not in modes
    finally:
        session.close()


def test_a_kill_during_a_mission_lands_nothing_and_the_next_mission_flies():
    # the operator's kill aborts the mission: a LOITER and a LAND sent to the killed vehicle
    # (its heartbeat still said armed) left it disarmed in AUTO.LAND, where it may not arm
    mission, session = runner_for(SHORT)
    try:
        runner = None

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and t > 1.0 and runner._abort_reason is None:
                session.link.kill()
                runner.abort("killed by the operator")

        runner = MissionRunner(mission, session, progress)
        result = runner.run()
        assert result.outcome == Outcome.ABORTED and result.reason == "killed by the operator"
        for _ in range(10):  # 2 s of vehicle time: its heartbeats say what it does now
            runner.driver.step()
        assert not session.link.telemetry.armed
        assert session.link.telemetry.mode != Px4Mode.LAND
        again = MissionRunner(mission, session).run()  # from OFFBOARD: to LOITER, then arm
        assert again.outcome == Outcome.COMPLETED, again.reason
    finally:
        session.close()


def test_a_vehicle_that_disarms_in_flight_fails_the_flight_and_is_left_alone():
    # the bridge lets go to the R/C pilot when its loop stalls (it disarms, the motors still
    # turn): the mission must stop there, and command nothing more (here a forced disarm)
    mission, session = runner_for(LONG)
    try:
        sent = []

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and t > 5.0 and not sent:
                sent.append(1)
                session.link.send(
                    mavlink.MAVLink_command_long_message(
                        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
                    )
                )

        result = MissionRunner(mission, session, progress).run()
        assert result.outcome == Outcome.FAILED, result.reason
        assert result.reason.startswith("the vehicle disarmed in flight ("), result.reason
        assert session.link.telemetry.mode == Px4Mode.OFFBOARD  # no hold or land was sent
    finally:
        session.close()


def test_a_vehicle_that_fails_its_preflight_checks_is_not_flown():
    params = SimParams(
        battery=BatteryParams(initial_charge=0.2),
        commander=CommanderParams(battery_critical=0.1, battery_warn=0.15),
    )
    mission, session = runner_for(LONG, params=params)
    try:
        result = MissionRunner(mission, session).run()
        assert result.outcome == Outcome.FAILED
        assert "battery 20% (need 30%)" in result.reason
        assert not session.link.telemetry.armed
    finally:
        session.close()


SHORT = """
name = "short"
height = 3.0
[[segment]]
type = "hover"
duration = 2
"""


def test_an_abort_during_the_preflight_never_starts_the_motors():
    mission, session = runner_for(SHORT)
    try:
        runner = None
        armed = []

        def progress(phase, segment, t, total, err):
            armed.append(session.link.telemetry.armed)
            if phase == Phase.PREFLIGHT:
                runner.abort("Ctrl-C")

        runner = MissionRunner(mission, session, progress)
        result = runner.run()
        assert result.outcome == Outcome.ABORTED and result.reason == "Ctrl-C"
        assert not any(armed) and not session.link.telemetry.armed
        assert runner.phase == Phase.DONE
    finally:
        session.close()


class _TakeoffTooHigh(MissionRunner):
    """The vehicle's take-off height 1 m over the mission's: the take-off never settles."""

    def _preflight(self):
        super()._preflight()
        self.params.set("MIS_TAKEOFF_ALT", float(self.mission.height) + 1.0)


def test_a_take_off_that_fails_in_the_air_is_landed():
    mission, session = runner_for(SHORT)
    try:
        result = _TakeoffTooHigh(mission, session).run()
        tel = session.link.telemetry
        assert result.outcome == Outcome.FAILED
        assert result.reason.startswith("no take-off to the mission height"), result.reason
        assert tel.landed == LandedState.ON_GROUND and not tel.armed
    finally:
        session.close()


SHORT_WITH_PARAMS = """
name = "gains"
[params]
HB_POS_TI = 10000
HB_VEL_P = 0.3
[[segment]]
type = "hover"
duration = 2
"""


def test_a_missions_params_are_flown_and_then_put_back():
    mission, session = runner_for(SHORT_WITH_PARAMS)
    seen = {}
    try:

        def progress(phase, segment, t, total, err):
            if phase == Phase.FLYING and not seen:
                seen.update(session.params.get_all())  # what the vehicle flies with

        result = MissionRunner(mission, session, progress).run()
        assert result.passed, result.reason
        assert seen["HB_POS_TI"] == pytest.approx(10000) and seen["HB_VEL_P"] == pytest.approx(0.3)
        assert result.params_set == {"HB_POS_TI": 10000.0, "HB_VEL_P": 0.3}
        assert result.params_kept == []
        after = session.params.get_all()
        assert after["HB_POS_TI"] == pytest.approx(2.3) and after["HB_VEL_P"] == pytest.approx(0.24)
    finally:
        session.close()


@pytest.mark.parametrize(
    ("line", "why"),
    [
        ("HB_NO_SUCH = 1", "parameter HB_NO_SUCH: no answer (the vehicle has no such parameter"),
        ("HB_VEL_P = 99", "set HB_VEL_P = 99: denied (Parameter HB_VEL_P = 99 refused"),
        ("COM_OBL_RC_ACT = 1.5", "set COM_OBL_RC_ACT = 1.5: denied (a whole number is needed)"),
    ],
)
def test_a_param_the_vehicle_lacks_or_refuses_stops_the_flight_before_take_off(line, why):
    text = SHORT_WITH_PARAMS.replace("HB_VEL_P = 0.3", line)
    mission, session = runner_for(text)
    try:
        result = MissionRunner(mission, session).run()
        assert result.outcome == Outcome.FAILED and why in result.reason, result.reason
        assert not session.link.telemetry.armed
        # what was set before the refusal is put back
        assert session.params.get("HB_POS_TI") == pytest.approx(2.3)
    finally:
        session.close()


def test_a_mission_with_hummingbird_params_does_not_start_over_a_sweeps_gains():
    # read as the loop's own, the sweep's gains would be put back after the flight
    mission, session = runner_for(SHORT_WITH_PARAMS)
    try:
        session.params.set("HB_VEL_TI", 1e4)
        session.params.set("HB_VEL_IMAX", 0.0)
        result = MissionRunner(mission, session).run()
        assert result.outcome == Outcome.FAILED and not session.link.telemetry.armed
        assert "the speed loop has a gain sweep's gains (HB_VEL_TI 10000, HB_VEL_IMAX 0)" in (
            result.reason
        )
        assert session.params.get("HB_POS_TI") == pytest.approx(2.3)  # nothing was set
    finally:
        session.close()


def test_a_lockstep_session_keeps_to_one_core_and_gives_the_others_back():
    """Ground station and vehicle take turns in lockstep: on one core (docs/performance.md);
    the thread that opened the session has its cores back when it closes."""
    before = os.sched_getaffinity(0)
    session = open_session(None, math.inf)
    try:
        mine = os.sched_getaffinity(0)
        vehicle = os.sched_getaffinity(session.vehicle._thread.native_id)
    finally:
        # from another thread, as the terminal UI's operator closes what it opened
        closer = threading.Thread(target=session.close)
        closer.start()
        closer.join()
    assert os.sched_getaffinity(0) == before
    assert vehicle == mine
    assert len(mine) == 1 or len(before) == 1
    assert mine <= before
