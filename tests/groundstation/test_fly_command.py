"""`groundstation fly`: its exit statuses and its log (signed both ways), a flight killed
with SIGKILL that keeps its log, Ctrl-C that aborts safely, and the summary naming every
parameter not restored; garbage collection as it was after a flight."""

import gc
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.tlog import RECEIVED, SENT, TlogReader
from groundstation.cli import main
from groundstation.commands.fly import _start_up_uncollected
from groundstation.commands.fly_progress import summary_table
from groundstation.flight.result import FlightResult, Outcome
from tests.groundstation.runner_helpers import LONG

ROOT = Path(__file__).resolve().parents[2]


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
    assert gc.isenabled() and gc.get_freeze_count() == 0  # the start-up's pause undone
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
    assert gc.isenabled() and gc.get_freeze_count() == 0  # undone on the way out too


@pytest.mark.parametrize("collecting", [True, False])
def test_the_start_up_pauses_collection_then_freezes_what_it_made(collecting):
    if not collecting:
        gc.disable()
    try:
        with _start_up_uncollected() as started:
            assert not gc.isenabled()
            started()
            assert gc.isenabled() == collecting and gc.get_freeze_count() > 0
        assert gc.isenabled() == collecting and gc.get_freeze_count() == 0
    finally:
        gc.enable()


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


def test_the_summary_names_every_parameter_not_restored():
    result = FlightResult(Outcome.FAILED, "link lost")
    result.params_set = {"HB_POS_TI": 10000.0}
    result.params_kept = ["HB_POS_TI", "HB_VEL_P"]  # the mission's, and an experiment's
    table = summary_table(result)
    assert "HB_POS_TI 10000 (NOT restored)" in table
    assert "parameters NOT restored: HB_VEL_P" in table
