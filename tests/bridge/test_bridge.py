"""The Hummingbird bridge: its port errors, its poll schedule, and the bridge against the
emulated LLP over a pseudo-terminal at 57600 baud in real time: arming by the gesture,
serial loss, the yaw clamp; MAVSDK's view of it; and a rectangle flown end to end through
`groundstation fly`, `groundstation bridge` and `groundstation sim --asctec-serial`."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import serial

from asctec.emulator.llp import EmulatedLlp, LlpConfig
from asctec.emulator.serial_server import LlpSerialServer
from asctec.packets import GpsData, LLStatus
from asctec.protocol import encode_packet
from autopilot.endpoint import Px4Endpoint
from bridge.backend import BridgeBackend
from bridge.check_file import load_check
from bridge.llp_link import BridgeError, LlpLink, open_serial, parse_serial_spec
from bridge.safety import BridgeSafety
from bridge.schedule import LOAD_LIMIT, FixTracker, PollSchedule
from bridge.server import CONTROL_BY
from bridge.sticks import YAW_LIMIT
from groundstation.trajectories.rectangle import Rectangle
from sim.backend import SimBackend
from sim.params import SimParams
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle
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
from tests.bridge.bridge_line import ModelledLine

ROOT = Path(__file__).resolve().parents[2]
HOME = (31.0252, 121.4337, 5.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- the port and the schedule ------------------------------------------------------------


def test_serial_specs():
    assert parse_serial_spec("/dev/ttyUSB0:115200") == ("/dev/ttyUSB0", 115200)
    assert parse_serial_spec("/dev/ttyUSB0") == ("/dev/ttyUSB0", 57600)
    assert parse_serial_spec("socket://127.0.0.1:5760") == ("socket://127.0.0.1:5760", 57600)
    assert parse_serial_spec("socket://127.0.0.1:5760", 115200)[1] == 115200
    url = "socket://127.0.0.1:5760?logging=debug"  # pyserial's options after the port
    assert parse_serial_spec(url) == (url, 57600)
    with pytest.raises(BridgeError, match="a port from 1 to 65535"):
        parse_serial_spec("socket://127.0.0.1:99999?logging=debug")
    with pytest.raises(BridgeError, match="baud 12345"):
        parse_serial_spec("/dev/ttyUSB0:12345")


def test_port_errors_name_the_port_and_the_reason(tmp_path):
    with pytest.raises(BridgeError, match=r"/nonexistent/tty: no such device"):
        open_serial("/nonexistent/tty", 57600)
    plain = tmp_path / "not-a-tty"
    plain.write_text("")
    with pytest.raises(BridgeError, match="not a serial device"):
        open_serial(str(plain), 57600)
    master, slave = os.openpty()
    path = os.ttyname(slave)
    first = open_serial(path, 57600)
    try:
        with pytest.raises(BridgeError, match="busy"):
            open_serial(path, 57600)
    finally:
        first.close()
        os.close(master)
        os.close(slave)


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


def test_the_schedule_fits_the_baud():
    slow, fast = PollSchedule(57600), PollSchedule(115200)
    assert slow.rate == 40 and slow.load <= LOAD_LIMIT
    assert fast.rate == 50 and fast.load < 0.6
    masks = [slow.mask(k, gps=False) for k in range(40)]
    assert all(m & 0x0004 for m in masks)  # IMU_CALCDATA every cycle
    assert sum(bool(m & 0x0001) for m in masks) == 2  # LL_STATUS at 2 Hz
    assert sum(bool(slow.mask(k, False, status_fast=True) & 1) for k in range(40)) == 10
    assert slow.mask(3, gps=True) & 0x0080
    with pytest.raises(ValueError, match="too slow"):
        PollSchedule(9600)


def fix(n: int) -> GpsData:
    return GpsData(latitude=310252000 + n, longitude=1214337000, status=3, heading=n * 7)


@pytest.mark.parametrize("phase_ms", [0, 3, 11, 19, 24])
def test_the_fix_tracker_locks_onto_the_receivers_phase(phase_ms):
    """A 5 Hz receiver at any phase against a 40 Hz cycle: after the first second each fix
    is read within a cycle of appearing, at about one poll per fix."""
    cycle, tracker = 0.025, FixTracker(0.025)
    polls, lags = 0, []
    answered: list[tuple[float, int]] = []
    for k in range(400):  # 10 s of cycles
        now = k * cycle
        n = int((now - phase_ms * 1e-3 + 1e-9) // 0.2)  # the receiver's fix number now
        for t, m in answered:  # replies come a cycle later
            tracker.seen(fix(m))
            if now > 2.0 and m != getattr(tracker, "_lag_n", None):
                tracker._lag_n = m
                lags.append(t - (m * 0.2 + phase_ms * 1e-3))
        answered = []
        if tracker.wanted(now):
            polls += now > 2.0
            answered.append((now, n))
    assert tracker.locked
    assert max(lags) < cycle + 1e-9, lags  # read within a cycle of the fix
    assert polls / 40 < 1.3  # 40 fixes in the last 8 s


def test_a_receiver_that_repeats_itself_is_polled_once_per_period():
    tracker = FixTracker(0.025)
    polls = sum(tracker.wanted(k * 0.025) and (tracker.seen(fix(0)) or True) for k in range(400))
    assert polls <= 60 and not tracker.locked


def test_a_lap_of_the_rectangle_on_the_modelled_line():
    """Deterministic and faster than real time: the bridge and the emulated LLP on a modelled
    57600 baud line fly one lap of Fig. 10's rectangle."""
    line = ModelledLine(57600, seed=10)
    b = line.backend
    try:
        assert line.run(5, lambda: b.state().estimator_ok)
        b.arm()
        assert line.run(3, lambda: b.state().armed)
        home = b.state().pos_enu.copy()
        b.set_setpoint(local_setpoint(pos=home + np.array([0, 0, 3])))
        assert line.run(15, lambda: abs(b.state().pos_enu[2] - home[2] - 3) < 0.1)
        line.run(3)
        lap = Rectangle(
            start=home + np.array([0, 0, 3]),
            length=7,
            width=5,
            speed=0.5,
            corners="round",
            corner_radius=1.0,
        )
        t0, errors = line.now, []

        def follow(t: float) -> None:
            sp = lap.sample(t - t0)
            b.set_setpoint(local_setpoint(pos=sp.pos, vel=sp.vel, acc=sp.acc, yaw=sp.yaw))
            errors.append(float(np.hypot(*(b.state().pos_enu[:2] - sp.pos[:2]))))

        line.run(lap.duration, each=follow)
        state = b.state()
    finally:
        line.close()
    print(f"modelled line: max tracking error {max(errors):.2f} m, mean {np.mean(errors):.2f} m")
    assert max(errors) < 0.8 and np.mean(errors) < 0.3
    assert abs(state.pos_enu[2] - home[2] - 3) < 0.3
    assert line.link.errors == 0 and line.link.counters.frames > 2000


class _QuietPort:
    def read(self, n: int) -> bytes:
        time.sleep(0.01)
        return b""

    def write(self, data: bytes) -> int:
        return len(data)

    def cancel_read(self) -> None:
        pass

    def close(self) -> None:
        pass


class _UnpluggedPort(_QuietPort):
    """A USB adapter pulled out (every read and open fails) until `plugged` again."""

    def __init__(self) -> None:
        self.plugged = True
        self.is_open = True
        self.opens = 0

    def read(self, n: int) -> bytes:
        if not (self.plugged and self.is_open):
            time.sleep(0.001)
            raise serial.SerialException("device reports readiness to read but returned no data")
        return super().read(n)

    def close(self) -> None:
        self.is_open = False

    def open(self) -> None:
        if not self.plugged:
            raise serial.SerialException("[Errno 2] could not open port /dev/ttyUSB0")
        self.is_open = True
        self.opens += 1


def test_an_adapter_plugged_back_is_opened_again():
    port = _UnpluggedPort()
    link = LlpLink(port)
    try:
        port.plugged = False
        time.sleep(1.5)  # tries to open it meanwhile fail
        assert port.opens == 0 and not port.is_open
        port.plugged = True
        end = time.monotonic() + 5.0
        while not link.counters.reopens and time.monotonic() < end:
            time.sleep(0.05)
        assert port.opens == 1 and link.counters.reopens == 1
    finally:
        link.close()


def test_a_run_of_bad_crcs_loses_the_link_and_good_frames_find_it_again():
    now = [0.0]
    link = LlpLink(_QuietPort(), clock=lambda: now[0])
    good = encode_packet(LLStatus(motors_on=1))
    try:
        for k in range(50):  # 1.25 s of good frames
            now[0] = k * 0.025
            link.receive(good)
            link.check_health()
        assert not link.lost
        bad = bytearray(good)
        bad[8] ^= 0xFF
        for _ in range(5):
            link.receive(bytes(bad))
        assert link.check_health() and link.errors == 6  # 5 CRC errors and the loss
        for k in range(20):
            now[0] = 1.3 + k * 0.025
            link.receive(good)
        assert link.check_health()  # not yet: 1 s of good frames first
        for k in range(30):
            now[0] = 1.8 + k * 0.025
            link.receive(good)
        assert not link.check_health()
    finally:
        link.close()


# -- the bridge against the emulator on a pty ----------------------------------------------


class Bench:
    """An emulated LLP on a pty in a thread, and a bridge backend cycling on it."""

    def __init__(self, bridge_gesture: str | None = None, **config) -> None:
        self.vehicle = SimVehicle(seed=4)
        self.vehicle.warm_up()
        self.llp = EmulatedLlp(SimBackend(self.vehicle), HOME, LlpConfig(**config))
        self.server = LlpSerialServer(self.llp, "pty", 57600)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        self.link = LlpLink(open_serial(self.server.address, 57600))
        self.backend = BridgeBackend(
            self.link,
            PollSchedule(57600),
            SimParams(),
            gesture=bridge_gesture or config.get("gesture", "sdk"),
            safety=BridgeSafety(unchecked=True),
        )
        self.commands = []

    def run(self, seconds: float, until=None) -> bool:
        period = 1.0 / self.backend.schedule.rate
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.backend.poll()
            self.link.imu_fresh.wait(CONTROL_BY * period)
            self.commands.append(self.backend.control())
            if until is not None and until():
                return True
            time.sleep(0.1 * period)
        return False

    def climb(self, above: float) -> None:
        """Arm and climb towards 2 m until higher than `above`."""
        b = self.backend
        assert self.run(5, lambda: b.state().estimator_ok), "no estimate from the LLP"
        b.arm()
        assert self.run(3, lambda: b.state().armed), "the motors did not start"
        b.set_setpoint(local_setpoint(pos=(0.0, 0.0, 2.0)))
        assert self.run(10, lambda: self.vehicle.truth().pos_W[2] > above), "no climb"

    def close(self) -> None:
        self.server.stop()
        self.thread.join(2)
        self.link.close()


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.close()


def test_arming_by_the_gesture_and_flying_a_setpoint(bench):
    b = bench.backend
    assert bench.run(5, lambda: b.state().estimator_ok), "no estimate from the LLP"
    assert not b.state().armed
    b.arm()
    assert bench.run(3, lambda: b.state().armed), "the motors did not start"
    assert bench.vehicle.armed
    gestures = [c for c in bench.commands if abs(c.yaw) == 2047]
    assert gestures and all(c.thrust == 0 and c.ctrl == 0x0C for c in gestures)
    b.set_setpoint(local_setpoint(pos=(0.0, 0.0, 2.0), yaw=math.radians(170)))
    bench.commands.clear()
    assert bench.run(
        12,
        lambda: abs(bench.vehicle.truth().pos_W[2] - 2.0) < 0.3 and abs(b.state().vel_enu[2]) < 0.2,
    ), "no climb to 2 m"
    # the heading step asks for a fast turn: the yaw stick stays clear of the gesture
    assert max(abs(c.yaw) for c in bench.commands) <= YAW_LIMIT
    neutral = [c for c in bench.commands if c.ctrl == 0x0C]  # after the gesture
    assert neutral and all(c.yaw == 0 and c.thrust == 0 for c in neutral)
    assert all(c.ctrl == 0x0F for c in bench.commands[len(neutral) :])
    state = b.state()
    assert state.link_errors == 0 and 11.0 < state.battery.voltage < 12.7
    b.disarm()
    assert bench.run(3, lambda: not bench.vehicle.armed), "the motors did not stop"


def test_a_lost_serial_link_lets_go(bench):
    b = bench.backend
    assert bench.run(5, lambda: b.state().estimator_ok)
    bench.server.stop()  # the cable is pulled
    bench.thread.join(2)
    assert bench.run(2, lambda: b.link.lost), "the loss was not noticed"
    state = b.state()
    assert not state.estimator_ok and state.link_errors >= 1
    assert bench.commands[-1].ctrl == 0  # the R/C has the vehicle


def test_a_gesture_that_does_nothing_is_reported():
    bench = Bench(bridge_gesture="sdk", gesture="toggle-positive")  # the bridge's is wrong
    try:
        b = bench.backend
        assert bench.run(5, lambda: b.state().estimator_ok)
        b.arm()
        bench.run(3.5)  # 1.5 s of gesture, then a status 1 s later to judge it on
        assert not bench.vehicle.armed and not b.state().armed
        assert "did not start" in (b.switch.problem or "")
        assert "did not start" in b.take_release() and b.take_release() is None
        bench.commands.clear()
        bench.run(2.0)  # given up: no more gestures
        assert not any(abs(c.yaw) == 2047 for c in bench.commands)
    finally:
        bench.close()


def test_the_serial_switch_off_refuses_the_arm_without_a_gesture():
    bench = Bench(serial_switch=False)
    try:
        b = bench.backend
        assert bench.run(5, lambda: b.state().estimator_ok)
        assert b.state().vehicle_problem == "R/C serial switch off"
        b.arm()
        bench.run(1.0)
        assert b.take_release() == "R/C serial switch off"
        assert not any(abs(c.yaw) == 2047 for c in bench.commands)
    finally:
        bench.close()


def test_a_kill_in_the_air_cuts_the_thrust_at_once(bench):
    b = bench.backend
    bench.climb(1.5)
    bench.commands.clear()
    b.disarm()
    assert bench.run(3, lambda: not bench.vehicle.armed), "the motors did not stop"
    assert all(c.thrust == 0 and not c.ctrl & 0x03 for c in bench.commands)
    assert bench.vehicle.truth().pos_W[2] < 1.6  # falling


def test_a_bridge_restarted_in_flight_keeps_its_hands_off(bench):
    bench.climb(1.8)
    bench.backend = fresh = BridgeBackend(bench.link, PollSchedule(57600), SimParams())
    endpoint = Px4Endpoint(fresh, [], origin=HOME)  # its commander boots disarmed
    bench.commands.clear()
    bench.run(3, lambda: endpoint.tick() and False)
    assert fresh.state().armed  # it sees the motors turning
    assert all(c.ctrl == 0 for c in bench.commands)  # and does not command them
    assert bench.vehicle.armed and bench.vehicle.truth().pos_W[2] > 1.0  # the R/C holds
    endpoint.commander.terminate()  # a kill still works
    fresh.disarm()
    assert bench.run(3, lambda: not bench.vehicle.armed)


# -- the bridge as a program ---------------------------------------------------------------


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


@pytest.fixture
def bridged():
    """`groundstation sim --asctec-serial pty` and `groundstation bridge` on it; yields the
    UDP port the bridge listens on for a ground station."""
    llp, line = start(["sim", "--asctec-serial", "pty", "--seed", "10"])
    assert "LLP emulator on /dev/" in line, line
    pty = line.split(" on ")[1].split()[0]
    port = free_udp_port()
    bridge, line = start(
        [
            "bridge",
            "--serial",
            f"{pty}:57600",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--unchecked",
        ]
    )
    assert "Hummingbird bridge" in line, line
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
    llp, line = start(["sim", "--asctec-serial", "pty", "--seed", "3"])
    pty = line.split(" on ")[1].split()[0]
    port = free_udp_port()
    bridge, _ = start(
        [
            "bridge",
            "--serial",
            f"{pty}:57600",
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
            "--unchecked",
        ]
    )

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
