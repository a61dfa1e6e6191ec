"""What the MAVLink endpoint costs: the simulated vehicle's real-time factor in lockstep
with its endpoint streaming telemetry (the vehicle in its own process, driven by a client
here), against the bare simulator, and the command round trip (COMMAND_LONG to COMMAND_ACK)
over loopback at real-time pace. Long grants measure the endpoint; 20 ms grants show what a
round trip per setpoint period costs (the ground station grants longer spans and stamps its
setpoints instead).

    python -m bench.mavlink_overhead [--seconds 60] [--commands 500]

Targets (issue 3): the endpoint costs less than half of the bare simulator's speed in fast
mode; round trip p99 under 5 ms at real-time pace.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time

import numpy as np

from common.mavlink.dialect import mavlink, mavutil
from common.mavlink.px4 import LOCKSTEP_COMMAND
from sim.server import InProcessVehicle, ServerConfig
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def bare_rtf(seconds: float) -> float:
    v = SimVehicle(seed=1, position=(0, 0, 3), airborne=True)
    v.set_setpoint(local_setpoint(pos=(0, 0, 3), yaw=0.0))
    v.warm_up()
    start = time.perf_counter()
    for _ in range(int(seconds * 50)):
        v.step(20)
    return seconds / (time.perf_counter() - start)


def client(url: str):
    c = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    for _ in range(120):  # until the vehicle is up (the first run compiles it)
        c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if c.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0) is not None:
            return c
    raise SystemExit("no heartbeat from the vehicle")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def lockstep_rtf(
    seconds: float, grant_ms: int, gcs_rates: bool, setpoints: bool
) -> tuple[float, int]:
    """RTF of a vehicle in its own process (`groundstation sim --speed max`) driven by grants
    of `grant_ms`, with (or without) a stamped setpoint every 20 ms; returns (RTF, messages
    received)."""
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation",
            "sim",
            "--speed",
            "max",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
        ],
        stdout=subprocess.DEVNULL,
    )
    try:
        c = client(f"udpout:127.0.0.1:{port}")
        if gcs_rates:  # what the ground station asks for when it flies a mission
            for msg_id in (32, 30, 85, 33):
                c.mav.command_long_send(
                    1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 20_000, 0, 0, 0, 0, 0
                )
                c.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        t_ms, received = 0, 0
        start = time.perf_counter()
        for _ in range(int(seconds * 1000 / grant_ms)):
            for k in range(t_ms + 20, t_ms + grant_ms + 1, 20) if setpoints else ():
                c.mav.set_position_target_local_ned_send(
                    k, 1, 1, 1, 0x09C0, 0, 0, -3, 0, 0, 0, 0, 0, 0, 0, 0
                )
            t_ms += grant_ms
            c.mav.command_int_send(1, 1, 0, LOCKSTEP_COMMAND, 0, 0, 0, 0, 0, 0, t_ms, 0, 0)
            while True:
                m = c.recv_match(blocking=True, timeout=10)
                if m is None:
                    raise SystemExit("lockstep grant not acknowledged")
                received += 1
                if m.get_type() == "COMMAND_ACK" and m.command == LOCKSTEP_COMMAND:
                    break
        return seconds / (time.perf_counter() - start), received
    finally:
        proc.terminate()
        proc.wait()


def round_trips(n: int) -> np.ndarray:
    with InProcessVehicle(ServerConfig(speed=1.0)) as vehicle:
        c = client(vehicle.url)
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            c.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 245, 0, 0, 0, 0, 0, 0)
            while True:
                m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=2)
                if m is None or m.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
                    break
            out.append(time.perf_counter() - t0)
            time.sleep(0.01)
        return np.array(out) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--commands", type=int, default=500)
    args = parser.parse_args()
    bare = bare_rtf(args.seconds)
    print(f"bare simulator (50 Hz chunks)                       : {bare:6.0f}x real time")
    for grant, gcs, sps in (
        (1000, False, False),
        (1000, False, True),
        (100, True, True),
        (20, True, True),
    ):
        rtf, n = lockstep_rtf(args.seconds, grant, gcs, sps)
        what = ("50 Hz GCS streams" if gcs else "default telemetry") + (
            " + 50 Hz setpoints" if sps else ""
        )
        print(
            f"endpoint, {what:36s}, {grant:4d} ms grants, {n / args.seconds:4.0f} msg/s out: "
            f"{rtf:5.0f}x ({rtf / bare:.0%} of bare)"
        )
    rtt = round_trips(args.commands)
    print(
        f"command round trip at real time, {len(rtt)} commands: "
        f"p50 {np.percentile(rtt, 50):.2f} ms, p99 {np.percentile(rtt, 99):.2f} ms, "
        f"max {rtt.max():.2f} ms"
    )


if __name__ == "__main__":
    main()
