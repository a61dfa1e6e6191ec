"""The ground station killed in flight (#12): `groundstation fly` dies with SIGKILL in the
middle of the circle; the simulated vehicle, a process of its own, fails safe within
COM_OF_LOSS_T of the last setpoint (holding where it is), then lands and disarms, and never
flies on. Watched from outside on a second link, at 4x real time."""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.px4 import Px4Mode

ROOT = Path(__file__).resolve().parents[2]
SPEED = 4.0
OFFBOARD_LOSS_TIMEOUT = 1.0  # COM_OF_LOSS_T, the vehicle's default
HOLD_TIME = 5.0  # COM_FAIL_ACT_T


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def groundstation(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "groundstation", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


class Watcher:
    """The vehicle seen from a link of its own: time, mode, arming, position, landing."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250)
        self.t, self.mode, self.armed, self.landed = 0.0, None, False, True
        self.xy, self.height = (0.0, 0.0), 0.0
        self.modes: list[Px4Mode | None] = []
        self.track: list[tuple[float, float]] = []

    def read(self, seconds: float) -> list[tuple[float, str, tuple[float, float]]]:
        """Watch for `seconds` of wall time; the STATUSTEXTs seen, each with the vehicle's
        time and x-y then."""
        texts = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=0.05)
            if m is None or m.get_srcSystem() != 1:
                continue
            self.t = m.time_boot_ms / 1000 if hasattr(m, "time_boot_ms") else self.t
            kind = m.get_type()
            if kind == "HEARTBEAT":
                self.mode = Px4Mode.from_custom_mode(m.custom_mode)
                self.modes.append(self.mode)
                self.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            elif kind == "LOCAL_POSITION_NED":
                self.xy, self.height = (m.y, m.x), -m.z
                self.track.append(self.xy)
            elif kind == "EXTENDED_SYS_STATE":
                self.landed = m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
            elif kind == "STATUSTEXT":
                texts.append((self.t, m.text, self.xy))
        return texts


def test_a_killed_ground_station_leaves_the_vehicle_holding_then_landing(tmp_path):
    command_port, watch_port = free_port(), free_port()
    w = Watcher(watch_port)
    vehicle = groundstation(
        "sim",
        "--speed",
        str(SPEED),
        "--mavlink",
        f"udpin:127.0.0.1:{command_port}",
        "--mavlink",
        f"udpout:127.0.0.1:{watch_port}",
    )
    fly = None
    try:
        fly = groundstation(
            "fly",
            str(ROOT / "missions" / "circle.toml"),
            "--connect",
            f"udpout:127.0.0.1:{command_port}",
            "--speed",
            str(SPEED),
            "--log-dir",
            str(tmp_path),
        )
        deadline = time.monotonic() + 90
        while not (w.mode == Px4Mode.OFFBOARD and w.height > 2.5):
            assert time.monotonic() < deadline, "never in offboard"
            assert fly.poll() is None, fly.stderr.read() if fly.stderr else ""
            w.read(0.2)
        w.read(2.0)  # 8 s of the circle
        os.kill(fly.pid, signal.SIGKILL)
        killed_at, kill_xy = w.t, w.xy
        w.modes.clear()
        w.track.clear()
        texts = w.read(3.0)  # 12 s of the vehicle's time
        failsafe = [(t, xy) for t, text, xy in texts if text.startswith("Failsafe: offboard")]
        assert failsafe, texts
        (failed_at, hold_xy), *_ = failsafe
        # in the vehicle's time, as it reports it: the last setpoint left up to 20 ms
        # before the kill, and the vehicle ticks every 20 ms
        assert failed_at - killed_at <= OFFBOARD_LOSS_TIMEOUT + 0.2, failed_at - killed_at
        deadline = time.monotonic() + 30
        while w.armed or not w.landed:
            assert time.monotonic() < deadline, "did not land"
            w.read(0.1)
        # until the failsafe it flew the last setpoint (0.67 m/s along the circle); then it
        # braked and held, and came down, in the wind: it did not fly on (the positions are
        # the vehicle's estimate, GPS noise in it)
        assert math.dist(hold_xy, kill_xy) < 0.67 * (OFFBOARD_LOSS_TIMEOUT + 0.5)
        assert len(w.track) > 10 and max(math.dist(xy, hold_xy) for xy in w.track) < 1.5
        # offboard (the last second), the hold, the landing; disarmed, back in offboard
        # (the mode the user chose, as PX4 returns to after a disarm)
        held = w.modes.index(Px4Mode.LOITER)
        assert Px4Mode.LAND in w.modes[held:]
        assert Px4Mode.OFFBOARD not in w.modes[held : w.modes.index(Px4Mode.LAND)]
    finally:
        for p in (fly, vehicle):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(5)
        w.conn.close()
