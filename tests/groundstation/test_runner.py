"""The mission runner's other endings: an operator abort, the vehicle leaving offboard, a
vehicle that will not arm, and the CLI's exit statuses and logs."""

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from common.mavlink.dialect import LandedState, mavlink, mavutil
from common.mavlink.px4 import Px4Mode
from common.mavlink.tlog import RECEIVED, SENT, TlogReader
from groundstation.cli import main
from groundstation.commands.fly_progress import summary_table
from groundstation.flight.result import FlightResult, Outcome
from groundstation.flight.session import open_session
from groundstation.mission.runner import MissionRunner, Phase
from groundstation.mission.schema import parse_mission
from sim.gains import CommanderParams
from sim.params import BatteryParams, SimParams
from sim.server import ServerConfig

ROOT = Path(__file__).resolve().parents[2]
LONG = """
name = "long"
[[segment]]
type = "circle"
radius = 3
speed = 0.6
laps = 3
[segment.checks]
tracking_error = 0.5
"""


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


def write(tmp_path, text):
    path = tmp_path / "m.toml"
    path.write_text(text)
    return path


def test_fly_exit_status_0_and_its_log_signed_both_ways(tmp_path, capsys):
    key = tmp_path / "k"
    assert main(["keygen", str(key)]) == 0
    logs = tmp_path / "logs"
    smoke = str(ROOT / "missions" / "smoke.toml")
    status = main(
        ["fly", smoke, "--speed", "max", "--log-dir", str(logs), "--signing-key", str(key)]
    )
    out = capsys.readouterr().out
    assert status == 0, out
    assert "4 of 4 checks passed" in out
    (flight,) = logs.iterdir()
    frames = list(TlogReader(flight / "flight.tlog").frames())
    assert {f.direction for f in frames} == {RECEIVED, SENT}
    assert all(f.raw[2] & mavlink.MAVLINK_IFLAG_SIGNED for f in frames)  # every message
    summary = json.loads((flight / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["exit_status"] == 0
    assert summary["seed"] == 1 and len(summary["checks"]) == 4
    assert "[[segment]]" in summary["mission_text"]
    assert summary["parameters"]["HB_VEL_P"] == pytest.approx(0.24)
    assert summary["parameters"]["COM_OBL_RC_ACT"] == 4
    log = mavutil.mavlink_connection(str(flight / "flight.tlog"))
    kinds = set()
    while (m := log.recv_match()) is not None:
        kinds.add(m.get_type())
    assert {
        "HEARTBEAT",
        "LOCAL_POSITION_NED",
        "SET_POSITION_TARGET_LOCAL_NED",
        "COMMAND_ACK",
    } <= kinds  # both directions


def test_fly_exit_status_1_when_a_check_fails(tmp_path, capsys):
    path = write(
        tmp_path,
        LONG.replace("laps = 3", "laps = 1").replace(
            "tracking_error = 0.5", "tracking_error = 0.01"
        ),
    )
    assert main(["fly", str(path), "--speed", "max", "--log-dir", str(tmp_path / "logs")]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_fly_exit_status_2_on_a_bad_mission(tmp_path, capsys):
    path = write(tmp_path, "[[segment]]\ntype = 'hover'\n")
    assert main(["fly", str(path), "--log-dir", str(tmp_path)]) == 2
    assert "missing 'duration'" in capsys.readouterr().err


def test_fly_exit_status_3_without_a_vehicle(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("groundstation.flight.session.CONNECT_TIMEOUT", 1.5)
    status = main(
        [
            "fly",
            str(ROOT / "missions" / "smoke.toml"),
            "--connect",
            "udpin:127.0.0.1:14999",
            "--log-dir",
            str(tmp_path),
        ]
    )
    assert status == 3
    assert "no vehicle heartbeat" in capsys.readouterr().err


def fly_circle(speed: float, log_dir: Path) -> subprocess.Popen:
    """`groundstation fly missions/circle.toml` at `speed` times real time, in the
    background."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation",
            "fly",
            str(ROOT / "missions" / "circle.toml"),
            "--speed",
            str(speed),
            "--log-dir",
            str(log_dir),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_a_killed_flight_keeps_its_log(tmp_path):
    """SIGKILL in flight: the tlog reads to its last whole record and the summary says the
    flight never ended (how much a kill may lose is `tests/common/test_tlog.py`'s)."""
    proc = fly_circle(2, tmp_path)
    try:
        deadline = time.monotonic() + 60
        tlog = None
        while time.monotonic() < deadline:
            found = list(tmp_path.glob("*/flight.tlog"))
            if found and found[0].stat().st_size > 50_000:
                tlog = found[0]
                break
            time.sleep(0.2)
        assert tlog is not None, "the flight did not start logging"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader = TlogReader(tlog)
    records = list(reader)
    assert len(records) > 500 and reader.bad_packets == 0 and reader.skipped_bytes == 0
    summary = json.loads((tlog.parent / "summary.json").read_text())
    assert summary["status"] == "flying"


def test_ctrl_c_aborts_safely(tmp_path):
    proc = fly_circle(4, tmp_path)
    out = ""
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            out += line
            if line.startswith("flying  circle"):
                break
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=90)
        out += rest
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, out + err
    assert "outcome: aborted (aborted by the operator)" in out
    assert "Traceback" not in err
    assert "landing" in out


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


def test_the_summary_names_every_parameter_not_restored():
    result = FlightResult(Outcome.FAILED, "link lost")
    result.params_set = {"HB_POS_TI": 10000.0}
    result.params_kept = ["HB_POS_TI", "HB_VEL_P"]  # the mission's, and an experiment's
    table = summary_table(result)
    assert "HB_POS_TI 10000 (NOT restored)" in table
    assert "parameters NOT restored: HB_VEL_P" in table
