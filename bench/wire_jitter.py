"""The 50 Hz setpoint stream of `groundstation fly --connect` as the wire sees it, with the
other core busy: interval error and drift of SET_POSITION_TARGET_LOCAL_NED, timestamped by
the kernel (SO_TIMESTAMPNS) in a relay process between the ground station and the vehicle.

    python -m bench.wire_jitter [--runs 5] [--seconds 40] [--no-hog]

Each run flies a mission of `--seconds` (a hover, then a lap of a circle) in real time with the
shipped command line, `groundstation fly MISSION --connect udpout:...`, to `groundstation
sim` (its own process) through the relay; a CPU hog spins on the last core. Target (issue
11): interval error p99 < 1 ms and max < 3 ms on the wire, run after run, zero drift.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.jitter import free_port, start_hog, start_vehicle

SET_POSITION_TARGET_LOCAL_NED = 84
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
MISSION = """name = "wire-jitter"
height = 3.0
[[segment]]
type = "hover"
duration = {hover}
[[segment]]
type = "circle"
radius = 2
period = {circle}
laps = 1
"""


def msgid(datagram: bytes) -> int:
    """The message id of a datagram's first MAVLink frame (-1 if none)."""
    if len(datagram) >= 10 and datagram[0] == 0xFD:
        return datagram[7] | datagram[8] << 8 | datagram[9] << 16
    if len(datagram) >= 6 and datagram[0] == 0xFE:
        return datagram[5]
    return -1


def relay(listen: int, vehicle: int, out: str, ready: object) -> None:
    """Forward datagrams both ways; write the kernel's receive time of every setpoint from
    the ground station to `out` (.npy, seconds) when the ground station goes quiet."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    gcs.bind(("127.0.0.1", listen))
    veh = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    veh.connect(("127.0.0.1", vehicle))
    ready.set()  # type: ignore[attr-defined]
    stamps: list[float] = []
    peer = None
    last = time.monotonic()
    while peer is None or time.monotonic() - last < 5.0:
        readable, _, _ = select.select([gcs, veh], [], [], 0.5)
        for sock in readable:
            if sock is gcs:
                data, anc, _, peer = gcs.recvmsg(4096, socket.CMSG_SPACE(16))
                last = time.monotonic()
                if msgid(data) == SET_POSITION_TARGET_LOCAL_NED:
                    for level, kind, raw in anc:
                        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                            sec, nsec = struct.unpack("qq", raw[:16])
                            stamps.append(sec + nsec * 1e-9)
                # the vehicle may not be up yet: the ground station sends again
                with contextlib.suppress(ConnectionRefusedError):
                    veh.send(data)
            else:
                try:
                    data = veh.recv(4096)
                except ConnectionRefusedError:
                    continue
                if peer is not None:
                    gcs.sendto(data, peer)
    np.save(out, np.array(stamps))


def longest_stream(stamps: np.ndarray, period: float) -> np.ndarray:
    """The longest run of setpoints without a gap of five periods (the offboard flight)."""
    breaks = np.nonzero(np.diff(stamps) > 5 * period)[0] + 1
    pieces = np.split(stamps, breaks)
    return max(pieces, key=len)


def fly_once(seconds: float, hog: bool, work: Path) -> np.ndarray:
    mission = work / "wire_jitter.toml"
    mission.write_text(MISSION.format(hover=seconds / 2, circle=seconds / 2))
    vport, rport = free_port(), free_port()
    vehicle = start_vehicle(vport)
    ctx = multiprocessing.get_context("spawn")
    ready = ctx.Event()
    out = str(work / "stamps.npy")
    relayer = ctx.Process(target=relay, args=(rport, vport, out, ready))
    relayer.start()
    ready.wait(10)
    hogger = start_hog() if hog else None
    try:
        command = [sys.executable, "-m", "groundstation", "fly", str(mission)]
        command += ["--connect", f"udpout:127.0.0.1:{rport}", "--log-dir", str(work / "logs")]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode not in (0, 1):
            raise SystemExit(f"wire_jitter: fly exited {done.returncode}: {done.stderr[-500:]}")
        relayer.join(30)
    finally:
        for p in (vehicle, hogger):
            if p is not None:
                p.kill()
        if relayer.is_alive():
            relayer.kill()
    return np.load(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--no-hog", action="store_true")
    args = parser.parse_args()
    period = 0.02
    worst_p99 = worst_max = 0.0
    for run in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            stamps = longest_stream(fly_once(args.seconds, not args.no_hog, Path(tmp)), period)
        errors = np.abs(np.diff(stamps) - period) * 1e3
        drift = ((stamps[-1] - stamps[0]) - (len(stamps) - 1) * period) * 1e3
        p99, top = float(np.percentile(errors, 99)), float(errors.max())
        worst_p99, worst_max = max(worst_p99, p99), max(worst_max, top)
        print(
            f"run {run + 1}: {len(stamps)} setpoints on the wire, interval error p50 "
            f"{np.percentile(errors, 50):.3f} ms, p99 {p99:.3f} ms, max {top:.3f} ms; "
            f"drift {drift:+.3f} ms over {stamps[-1] - stamps[0]:.1f} s",
            flush=True,
        )
    print(f"worst of {args.runs} runs: p99 {worst_p99:.3f} ms, max {worst_max:.3f} ms")


if __name__ == "__main__":
    main()
