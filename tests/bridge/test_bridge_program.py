"""The bridge as a program: `groundstation bridge` says what is wrong in one line, flies a
rectangle end to end with `groundstation fly` and `groundstation sim --asctec-serial`, looks
to MAVSDK like the simulated vehicle, and runs the props-off check unattended."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.check_file import load_check
from tests.autopilot.test_mavsdk_conformance import (
    FlightMode,
    TelemetryAsync,
    _destroy,
    _healthy,
    _home,
    connect,
    run,
    until,
)

ROOT = Path(__file__).resolve().parents[2]
HOME = (31.0252, 121.4337, 5.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_command_line_says_what_is_wrong_in_one_line(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "groundstation", "bridge", "--serial", "/nonexistent/tty"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 3
    assert done.stderr.strip().count("\n") == 0 and "no such device" in done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "groundstation", "bridge", "--serial", "/dev/ttyUSB9:1234"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "baud 1234" in done.stderr and "Traceback" not in done.stderr


def start(args: list[str], first_line: bool = True) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = proc.stdout.readline() if first_line else ""
    return proc, line


def stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"{proc.args} did not stop within 10 s of SIGTERM") from None
    assert "Traceback" not in err, err
    return err


def start_bridged(seed: int, mavlink: str) -> tuple[subprocess.Popen, str, subprocess.Popen, str]:
    """`groundstation sim --asctec-serial pty --seed SEED` and `groundstation bridge
    --unchecked` on it, on MAVLink `mavlink`: the emulator, its first line, the bridge, its
    first line."""
    llp, llp_line = start(["sim", "--asctec-serial", "pty", "--seed", str(seed)])
    pty = llp_line.split(" on ")[1].split()[0]
    args = ["bridge", "--serial", f"{pty}:57600", "--mavlink", mavlink, "--unchecked"]
    bridge, bridge_line = start(args)
    return llp, llp_line, bridge, bridge_line


@pytest.fixture
def bridged():
    """The emulator and the bridge on it; yields the UDP port the bridge listens on for a
    ground station."""
    port = free_udp_port()
    llp, line, bridge, bridge_line = start_bridged(10, f"udpin:127.0.0.1:{port}")
    assert "LLP emulator on /dev/" in line, line
    assert "Hummingbird bridge" in bridge_line, bridge_line
    yield port, bridge
    stop(bridge)
    stop(llp)


def test_a_rectangle_through_the_bridge(bridged, tmp_path):
    port, _ = bridged
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "groundstation",
            "fly",
            str(ROOT / "tests/data/bridge_rectangle.toml"),
            "--connect",
            f"udpout:127.0.0.1:{port}",
            "--log-dir",
            str(tmp_path),
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=240,
    )
    print(done.stdout)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads(next(tmp_path.glob("*/summary.json")).read_text())
    check = summary["checks"][0]
    assert check["check"] == "tracking_error" and check["passed"]
    print(f"bridge rectangle: tracking error {check['value']:.2f} m (paper: 0.5 m)")
    assert summary["parameters"]["HB_VEL_P"] == pytest.approx(0.24)  # the same table


def test_mavsdk_sees_the_bridge_as_the_simulated_vehicle():
    port = free_udp_port()
    llp, _, bridge, _ = start_bridged(3, f"udpout:127.0.0.1:{port}")

    async def scenario():
        mavsdk, system = await connect(port)
        try:
            assert (await system.autopilot_type()).name == "PX4"
            assert (await system.vehicle_type()).name == "MULTICOPTER"
            tel = TelemetryAsync(system)
            health = await until(lambda: _healthy(tel), 30, "health all ok")
            assert health.is_armable
            assert await tel.flight_mode() == FlightMode.POSCTL
            home = await until(lambda: _home(tel), 10, "home position")
            position = await tel.position()
            battery = await tel.battery()
            return home, position, battery
        finally:
            await _destroy(mavsdk)

    try:
        home, position, battery = run(scenario())
    finally:
        stop(bridge)
        stop(llp)
    assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-4)
    assert position.latitude_deg == pytest.approx(HOME[0], abs=1e-4)
    assert position.longitude_deg == pytest.approx(HOME[1], abs=1e-4)
    assert abs(position.relative_altitude_m) < 1.0
    assert 11.0 < battery.voltage_v < 12.7


def test_the_props_off_check_unattended_on_the_command_line(tmp_path):
    """`--props-off-check --yes` with nobody at the frame: what needs no hands is measured, what
    needs them fails, and the bridge then refuses to arm with that file."""
    llp, line = start(["sim", "--asctec-serial", "pty", "--seed", "5"])
    pty = line.split(" on ")[1].split()[0]
    path = tmp_path / "hb.toml"
    try:
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "groundstation",
                "bridge",
                "--serial",
                f"{pty}:57600",
                "--props-off-check",
                "--yes",
                "--no-hover",
                "--check-file",
                str(path),
            ],
            check=False,
            capture_output=True,
            text=True,
            timeout=180,
        )
    finally:
        stop(llp)
    print(done.stdout)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    check = load_check(path)
    verdicts = {s.name: s.passed for s in check.steps}
    assert verdicts["link"] and verdicts["gesture"] and verdicts["zero-thrust yaw"]
    assert not verdicts["axes"] and not verdicts["controller"]  # nobody tilted the frame
    assert check.vehicle.gesture == "sdk" and check.vehicle.command_timeout == pytest.approx(
        0.5, abs=0.15
    )
    assert f"{path}: props-off check failed at 'switch'" in done.stdout
    # the bridge with this file: a one-line refusal reason, and bad files named
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nbaud = 1\n")
    for args, code, text in (
        (["--check-file", str(bad)], 2, "bad.toml: vehicle.baud = 1: must be >= 9600"),
        (["--check-file", str(path), "--axes", "ccny"], 2, "--axes ccny: the props-off check"),
        (["--check-file", str(path), "--unchecked"], 2, "one or the other"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "groundstation", "bridge", "--serial", "/dev/null", *args],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == code and text in done.stderr, done.stderr
        assert done.stderr.strip().count("\n") == 0
