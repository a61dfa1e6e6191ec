"""Flights over a bad radio (`--impair`): the smoke mission passes its checks with a
tenth of everything lost both ways, duplicates and reordering, in lockstep (the vehicle's
end impairing what it sends, or the ground station impairing both ways, `both`); and
paced, with 50 +- 20 ms of delay on top; the whole parameter list arrives with a fifth
lost both ways; a 2 s cut of the setpoints in offboard makes the vehicle fail safe within
COM_OF_LOSS_T + 0.2 s, the ground station sees it, and what it sends once the link is back
is obeyed; a ground station gone silent mid-sweep leaves the vehicle landing on its own
gains. (The rectangle at the same impairments: `docs/reliability.md`.)"""

from __future__ import annotations

import contextlib
import math
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.impair import parse_impairment
from common.mavlink.tlog import RECEIVED, SENT, TlogReader
from groundstation.cli import main
from groundstation.flight.session import open_session

SMOKE = str(Path(__file__).resolve().parents[2] / "missions" / "smoke.toml")


@pytest.mark.parametrize(
    ("speed", "impair"),
    [
        ("max", "loss=10%,duplicate=1%,reorder=1%,seed=1"),
        ("2", "loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,seed=2"),
        ("max", "loss=10%,duplicate=1%,reorder=1%,both,seed=3"),  # one end, both ways
    ],
    ids=["lockstep", "paced", "lockstep-one-end"],
)
def test_the_smoke_flight_passes_over_a_bad_radio(speed, impair, tmp_path, capsys):
    status = main(["fly", SMOKE, "--speed", speed, "--impair", impair, "--log-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0, out + _digest(tmp_path)
    assert "4 of 4 checks passed" in out


def _digest(log_dir: Path) -> str:
    """What a failed flight's tlog shows of its commands and of the vehicle's stream: each
    COMMAND_LONG sent and COMMAND_ACK received, and the messages received per second."""
    lines, per_second = [], {}
    for tlog in log_dir.rglob("*.tlog"):
        t0 = None
        for r in TlogReader(tlog):
            t0 = r.time if t0 is None else t0
            kind, t = r.msg.get_type(), r.time - t0
            if r.direction == RECEIVED:
                per_second[int(t)] = per_second.get(int(t), 0) + 1
            if kind in ("COMMAND_LONG", "COMMAND_ACK"):
                result = getattr(r.msg, "result", "")
                lines.append(f"  {t:7.3f} {kind} {r.msg.command} {result}")
    rates = " ".join(f"{s}:{n}" for s, n in sorted(per_second.items()))
    return "\n".join(["tlog:", *lines, f"  received per second: {rates}"])


def test_the_full_parameter_list_arrives_at_a_fifth_lost_both_ways():
    session = open_session(None, math.inf, impairment=parse_impairment("loss=20%,seed=5"))
    try:
        table = session.vehicle.server.endpoint.parameters.table
        for _ in range(5):  # several datagrams of values each: some lost, some not
            params = session.params.get_all()
            assert len(params) == len(table)  # every one, re-asked by index when lost
            assert params["HB_VEL_P"] == pytest.approx(table.params.controller.vel_p)
        assert session.params.retries > 0
    finally:
        session.close()


@contextlib.contextmanager
def _vehicle(tmp_path: Path, speed: int) -> Iterator[tuple[int, Path]]:
    """`groundstation sim` on a udpin port of its own, paced at `speed`: (port, its tlog)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tlog = tmp_path / "vehicle.tlog"
    vehicle = subprocess.Popen(
        [
            *GS,
            "sim",
            "--speed",
            str(speed),
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--tlog",
            str(tlog),
        ],
        stdout=subprocess.DEVNULL,
    )
    try:
        yield port, tlog
    finally:
        vehicle.terminate()
        vehicle.wait(10)


def _ground_station(
    command: list[str], port: int, speed: int, cut: str, tmp_path: Path, timeout: float
) -> subprocess.CompletedProcess[str]:
    """`groundstation COMMAND` connected to the vehicle at `port`, its uplink cut as `cut`."""
    return subprocess.run(
        [
            *GS,
            *command,
            "--connect",
            f"udpout:127.0.0.1:{port}",
            "--speed",
            str(speed),
            "--impair",
            f"cut={cut}",
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


GS = [sys.executable, "-m", "groundstation"]


def test_a_two_second_cut_in_offboard_fails_safe_and_the_ground_station_takes_over(tmp_path):
    with _vehicle(tmp_path, 2) as (port, tlog):
        # what the ground station sends is cut 7 s after it connects
        fly = _ground_station(["fly", SMOKE], port, 2, "7s+2s", tmp_path, 120)
    assert fly.returncode == 1, fly.stdout + fly.stderr
    assert "outcome: aborted" in fly.stdout and "offboard" in fly.stdout  # it saw it
    assert "landing" in fly.stdout.split("outcome:")[0]  # its hold and landing were obeyed
    setpoints, failsafe = [], None
    for r in TlogReader(tlog):
        kind = r.msg.get_type()
        if r.direction == RECEIVED and kind == "SET_POSITION_TARGET_LOCAL_NED":
            if failsafe is None:
                setpoints.append(r.time)
        elif (
            r.direction == SENT and kind == "STATUSTEXT" and "offboard setpoints lost" in r.msg.text
        ):
            failsafe = failsafe or r.time
    assert failsafe is not None, "no failsafe"
    gap = failsafe - setpoints[-1]  # the vehicle's time: its tlog is stamped with it
    assert 1.0 <= gap <= 1.0 + 0.2, gap  # COM_OF_LOSS_T = 1 s


def _read_params(port: int, names: tuple[str, ...]) -> dict[str, float]:
    """The vehicle's values of `names`, read over MAVLink by a client of its own."""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254)
    try:
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        out: dict[str, float] = {}
        end = time.monotonic() + 10.0
        while len(out) < len(names) and time.monotonic() < end:
            for name in names:
                if name not in out:
                    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is not None and m.param_id in names:
                out[m.param_id] = m.param_value
        return out
    finally:
        conn.close()


def test_a_ground_station_silent_mid_sweep_leaves_the_vehicle_its_own_gains(tmp_path):
    # GIVEN a gain sweep flying the speed loop as P alone near its ultimate gain
    # WHEN the ground station's uplink goes silent for good (6 s into the flight at 4x: the
    #   first gain's kicks)
    # THEN the vehicle's failsafe holds and lands on the loop's own gains, which it put
    #   back itself, and says so; tune names what it could not put back
    with _vehicle(tmp_path, 4) as (port, tlog):
        # cut for good: longer than tune waits
        tune = _ground_station(["tune", "--loop", "speed"], port, 4, "6s+60s", tmp_path, 180)
        after = _read_params(port, SWEPT)
    assert tune.returncode == 3, tune.stdout + tune.stderr
    assert "could not be put back from here" in tune.stderr and "HB_VEL_P" in tune.stderr
    assert after == pytest.approx(dict(zip(SWEPT, (0.24, 1.25, 0.31, 12.0), strict=True)))
    sweep, restored, landed = None, None, None
    for r in TlogReader(tlog):
        msg = r.msg
        if (
            r.direction == RECEIVED
            and msg.get_type() == "PARAM_SET"
            and msg.param_id == "HB_VEL_TI"
        ):
            sweep = sweep or (msg.param_value == pytest.approx(1e4) and r.time)
        elif r.direction == SENT and msg.get_type() == "STATUSTEXT":
            if msg.text.startswith("Gains set in flight restored (failsafe)"):
                restored = restored or r.time
            elif msg.text.startswith("Disarmed"):
                landed = r.time
    assert sweep and restored and landed and sweep < restored < landed, (sweep, restored, landed)


SWEPT = ("HB_VEL_P", "HB_VEL_TI", "HB_VEL_TD", "HB_VEL_IMAX")
