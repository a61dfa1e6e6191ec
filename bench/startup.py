"""Start-up time of `groundstation fly --connect` on an external vehicle: from the process
start to its first MAVLink message and to the vehicle's first heartbeat.

    python -m bench.startup [--runs 10] [--mission missions/smoke.toml]

A `groundstation sim` in real time (its own process) sends to a loopback port; each run
starts `groundstation fly MISSION --connect udpin:127.0.0.1:PORT` in a fresh interpreter and
reads the times of its first received records from the flight's tlog (a received message
is logged the moment the link's reader parses it). The first heartbeat comes up to 1 s
after the link opens (the vehicle beats at 1 Hz): the first message (telemetry at 15 Hz and
more) is the measure of the ground station's own start-up. The run is then killed.
"""

from __future__ import annotations

import argparse
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.jitter import free_port

HEARTBEAT_ID = 0


def _first_records(tlog: Path) -> tuple[float, float] | None:
    """(unix time of the first received record, of the first received HEARTBEAT)."""
    if not tlog.exists():
        return None
    data = tlog.read_bytes()
    first = beat = None
    i = 0
    while i + 8 + 10 <= len(data):
        (usec,) = struct.unpack(">Q", data[i : i + 8])
        packet = data[i + 8 :]
        length = packet[1] + (12 if packet[0] == 0xFD else 8)
        if packet[0] == 0xFD and packet[2] & 1:
            length += 13  # signed
        received = usec & 3 == 0
        msg_id = int.from_bytes(packet[7:10], "little") if packet[0] == 0xFD else packet[5]
        if received:
            first = first or usec * 1e-6
            if msg_id == HEARTBEAT_ID:
                beat = usec * 1e-6
                break
        i += 8 + length
    return (first, beat) if first and beat else None


def one_run(mission: str, port: int, timeout: float = 20.0) -> tuple[float, float]:
    """(seconds to the first message, to the first heartbeat) of one `fly --connect`."""
    with tempfile.TemporaryDirectory() as logs:
        start = time.time()
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "groundstation",
                "fly",
                mission,
                "--connect",
                f"udpin:127.0.0.1:{port}",
                "--log-dir",
                logs,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            end = start + timeout
            while time.time() < end:
                tlogs = list(Path(logs).glob("*/flight.tlog"))
                got = _first_records(tlogs[0]) if tlogs else None
                if got is not None:
                    return got[0] - start, got[1] - start
                time.sleep(0.02)
            raise RuntimeError("no heartbeat within the timeout")
        finally:
            proc.kill()
            proc.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--mission", default="missions/smoke.toml")
    args = parser.parse_args()
    port = free_port()
    vehicle = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--mavlink", f"udpout:127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL,
    )
    try:
        time.sleep(3.0)  # the vehicle loads its kernels
        runs = np.array([one_run(args.mission, port) for _ in range(args.runs)])
    finally:
        vehicle.terminate()
        vehicle.wait()
    for col, what in ((0, "first message"), (1, "first heartbeat")):
        v = runs[:, col]
        print(
            f"process start to {what:15}: median {np.median(v):.2f} s, "
            f"min {v.min():.2f} s, max {v.max():.2f} s ({args.runs} runs)"
        )


if __name__ == "__main__":
    main()
