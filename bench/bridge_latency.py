"""Setpoint-to-CTRL_INPUT latency through the Hummingbird bridge, and the command and
telemetry rates it achieves, at 57600 and 115200 baud, in real time.

    python -m bench.bridge_latency [--seconds 20] [--bauds 57600,115200]

The emulated LLP runs here on a pseudo-terminal, `groundstation bridge` in a process of its
own. Armed on the ground in offboard, the ground station's 50 Hz setpoints flip the heading
between +30 and -30 degrees every half second; the yaw stick of the bridge's CTRL_INPUT
flips sign with them. Latency: from the send of the first setpoint of a flip to the
arrival at the LLP (after the serial line) of the first CTRL_INPUT with the new sign.
Rates are counted at the LLP: commands received, polls answered, IMU_CALCDATA frames sent,
bytes each way. The command period bounds the latency from below (a setpoint waits for the
next cycle's fresh IMU sample), the line's byte time adds to it.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import threading
import time

import numpy as np

from asctec.emulator.llp import EmulatedLlp
from asctec.emulator.serial_server import LlpSerialServer
from asctec.protocol import Command
from bench.jitter import free_port
from common.mavlink.px4 import Px4Mode
from groundstation.flight.streamer import setpoint_message
from groundstation.link.param_client import ParameterClient
from groundstation.link.vehicle_link import VehicleLink
from groundstation.trajectories.base import Setpoint
from sim.backend import SimBackend
from sim.server import SHANGHAI
from sim.vehicle import SimVehicle

FLIP = 0.5  # seconds between heading flips
RATE = 50.0  # setpoints per second


class Watched(EmulatedLlp):
    """The emulated LLP, noting when each CTRL_INPUT and poll arrives."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.arrivals: list[tuple[float, int]] = []
        self.polls = 0
        self.imu_frames = 0

    def handle(self, command: Command) -> bytes:
        if command.kind == "di":
            self.arrivals.append((time.monotonic(), command.value.yaw))
        elif command.kind == "p":
            self.polls += 1
            self.imu_frames += bool(int(command.value) & 0x0004)
        return super().handle(command)


def measure(baud: int, seconds: float) -> dict[str, float]:
    vehicle = SimVehicle(seed=5)
    vehicle.warm_up()
    llp = Watched(SimBackend(vehicle), SHANGHAI)
    server = LlpSerialServer(llp, "pty", baud)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    port = free_port()
    bridge = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation",
            "bridge",
            "--serial",
            f"{server.address}:{baud}",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--unchecked",  # the emulator: no props-off check to load
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        link = VehicleLink(f"udpout:127.0.0.1:{port}")
        link.wait_connected(60.0)
        tel = link.telemetry
        end = time.monotonic() + 30
        while not (tel.prearm_ok and tel.home_enu is not None) and time.monotonic() < end:
            time.sleep(0.1)
        here = tel.pos_enu.copy()
        flips: list[tuple[float, int]] = []
        sign = 1

        def send(yaw: float) -> None:
            sp = Setpoint(here, np.zeros(3), np.zeros(3), yaw)
            link.send(setpoint_message(sp, 0, link.target))

        def hold(seconds: float) -> None:
            for _ in range(round(seconds * RATE)):
                send(0.0)
                time.sleep(1 / RATE)

        ParameterClient(link).set("COM_DISARM_PRFLT", 0.0)  # stay armed on the ground
        hold(0.5)  # PX4's rule: setpoints before offboard
        link.set_mode(Px4Mode.OFFBOARD)
        link.arm()
        hold(1.0)  # the motor gesture
        t0 = time.monotonic()
        k = 0
        counts0 = (len(llp.arrivals), llp.polls, llp.imu_frames, server.bytes_in, server.bytes_out)
        while time.monotonic() - t0 < seconds:
            now = time.monotonic()
            flip = int((now - t0) / FLIP)
            new_sign = 1 if flip % 2 == 0 else -1
            if new_sign != sign:
                sign = new_sign
                flips.append((now, sign))
            send(sign * math.radians(30))
            k += 1
            time.sleep(max(0.0, t0 + k / RATE - time.monotonic()))
        wall = time.monotonic() - t0
        counts = (len(llp.arrivals), llp.polls, llp.imu_frames, server.bytes_in, server.bytes_out)
        link.disarm()
        link.close()
    finally:
        bridge.terminate()
        bridge.wait(10)
        server.stop()
        thread.join(2)
    cmds = llp.arrivals
    lags = []
    for t_flip, s in flips:
        # the yaw stick's sign is the opposite of the ENU yaw error's (clockwise positive)
        after = [t for t, yaw in cmds if t >= t_flip and yaw * -s > 50]
        if after:
            lags.append(after[0] - t_flip)
    d = [b - a for a, b in zip(counts0, counts, strict=True)]
    return {
        "baud": baud,
        "flips": len(flips),
        "measured": len(lags),
        "p50": float(np.percentile(lags, 50)) * 1e3 if lags else math.nan,
        "p99": float(np.percentile(lags, 99)) * 1e3 if lags else math.nan,
        "max": max(lags) * 1e3 if lags else math.nan,
        "commands": d[0] / wall,
        "polls": d[1] / wall,
        "imu": d[2] / wall,
        "up": d[3] / wall,
        "down": d[4] / wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--bauds", default="57600,115200")
    args = parser.parse_args()
    print(
        f"{'baud':>7} {'flips':>5} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} "
        f"{'cmd/s':>6} {'imu/s':>6} {'up B/s':>7} {'down B/s':>8} {'load':>5}"
    )
    for baud in (int(b) for b in args.bauds.split(",")):
        r = measure(baud, args.seconds)
        print(
            f"{r['baud']:>7} {r['measured']:>2}/{r['flips']:<2} {r['p50']:>7.1f} "
            f"{r['p99']:>7.1f} {r['max']:>7.1f} {r['commands']:>6.1f} {r['imu']:>6.1f} "
            f"{r['up']:>7.0f} {r['down']:>8.0f} {r['down'] / (baud / 10):>5.0%}"
        )


if __name__ == "__main__":
    main()
