"""Does a flood of new UDP ports make the vehicle slow? `groundstation sim` in real time with
signing on, a signed ground station connected, then one unsigned RADIO_STATUS (which
signing lets through) from each of N new ports: the vehicle's CPU, its lag behind the wall
clock, what the first 100 flooding ports receive, and whether the ground station is still
answered. With `--unsigned`, signing is off and the flood is of heartbeats.

    python -m bench.peer_flood [--base REV] [--ports 3000 15000 27000] [--unsigned]

With `--base`, the code of that git revision is measured too, in the same run.
"""

from __future__ import annotations

import argparse
import os
import select
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil

from bench.jitter import cpu_seconds, free_port
from common.mavlink.dialect import mavlink
from common.mavlink.signing import sign

ROOT = Path(__file__).resolve().parents[1]
KEY = bytes(range(1, 33))
SETTLE = 3.0  # s of idle measured before the flood
AFTER = 8.0  # s measured after it
SPIES = 100  # the flood's first ports, kept open to count what the vehicle sends them


@dataclass
class Figures:
    """What one flood did."""

    idle_cpu: float  # % of one core before the flood
    flood_s: float  # wall time the attacker took to register its ports
    cpu: float  # % of one core in the `after` seconds after the flood
    lag_start: float  # s the vehicle's time is behind the wall clock just after it
    lag_end: float  # ... and `after` seconds later
    to_attacker: int  # messages the SPIES received in 2 s
    answered: bool  # the ground station's REQUEST_MESSAGE answered after the flood


class Watcher(threading.Thread):
    """The ground station: signed, reading everything; the vehicle's lag from ATTITUDE."""

    def __init__(self, port: int, signed: bool) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=255, source_component=190
        )
        if signed:
            sign(self.conn.mav, KEY)
        self.offset: float | None = None  # wall minus vehicle time at the first ATTITUDE
        self.lag = 0.0
        self.acks = 0
        self.stopping = False

    def run(self) -> None:
        beat = 0.0
        while not self.stopping:
            if time.monotonic() - beat >= 1.0:
                beat = time.monotonic()
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
            m = self.conn.recv_match(blocking=True, timeout=0.1)
            if m is None:
                continue
            if m.get_type() == "ATTITUDE":
                off = time.monotonic() - m.time_boot_ms / 1000
                if self.offset is None:
                    self.offset = off
                self.lag = off - self.offset
            elif m.get_type() == "COMMAND_ACK" and m.command == 512:
                self.acks += 1


def _flood_packet(signed: bool) -> bytes:
    """What signing lets through unsigned (RADIO_STATUS); without signing, a heartbeat."""
    mav = mavlink.MAVLink(None, srcSystem=51, srcComponent=68)
    if signed:
        return mavlink.MAVLink_radio_status_message(200, 190, 100, 90, 80, 0, 0).pack(mav)
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)


def _received(spies: list[socket.socket], seconds: float) -> int:
    """How many messages the `spies` received in the next `seconds`."""
    parser = mavlink.MAVLink(None)
    received, end = 0, time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        for s in select.select(spies, [], [], left)[0]:
            received += len(parser.parse_buffer(s.recv(65536)) or [])
    for s in spies:
        s.close()
    return received


def flood_once(
    code: Path, ports: int, key_file: Path | None, settle: float = SETTLE, after: float = AFTER
) -> Figures:
    """Start the vehicle from `code` (signing with `key_file`, if given), measure it idle
    for `settle` seconds, flood it from `ports` new ports, and measure it for `after`."""
    port = free_port()
    env = dict(os.environ, PYTHONPATH=str(code))
    command = [sys.executable, "-m", "groundstation", "sim", "--mavlink", f"udpin:127.0.0.1:{port}"]
    if key_file:
        command += ["--signing-key", str(key_file)]
    vehicle = subprocess.Popen(
        command,
        cwd=code,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    gcs = Watcher(port, key_file is not None)
    try:
        gcs.start()
        end = time.monotonic() + 300  # a revision's first start compiles its kernels
        while gcs.offset is None and time.monotonic() < end:
            time.sleep(0.1)
        time.sleep(2.0)
        c0, t0 = cpu_seconds(vehicle.pid), time.monotonic()
        time.sleep(settle)
        idle = 100 * (cpu_seconds(vehicle.pid) - c0) / (time.monotonic() - t0)
        packet = _flood_packet(key_file is not None)
        spies = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(SPIES)]
        start = time.monotonic()
        for s in spies:
            s.sendto(packet, ("127.0.0.1", port))
        for _ in range(ports - SPIES):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.sendto(packet, ("127.0.0.1", port))
        flood_s = time.monotonic() - start
        c0, t0 = cpu_seconds(vehicle.pid), time.monotonic()
        lag_start = gcs.lag
        received = _received(spies, 2.0)
        time.sleep(max(0.0, after - (time.monotonic() - t0)))
        cpu = 100 * (cpu_seconds(vehicle.pid) - c0) / (time.monotonic() - t0)
        lag_end = gcs.lag
        acks = gcs.acks
        gcs.conn.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        time.sleep(1.0)
        return Figures(idle, flood_s, cpu, lag_start, lag_end, received, gcs.acks > acks)
    finally:
        gcs.stopping = True
        vehicle.terminate()
        vehicle.wait(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", metavar="REV", help="measure this git revision too")
    ap.add_argument("--ports", type=int, nargs="+", default=[3000, 15000, 27000])
    ap.add_argument("--unsigned", action="store_true", help="signing off: a heartbeat flood")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        key_file = Path(tmp) / "key"
        key_file.write_text(KEY.hex())
        key_file.chmod(0o600)
        codes = [("working tree", ROOT)]
        if args.base:
            base = Path(tmp) / "base"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.base],
                check=True,
                capture_output=True,
            )
            codes.insert(0, (args.base, base))
        try:
            print(
                "code          ports  idle CPU  flood s  CPU after  lag s (0 -> 8 s)  "
                "to attacker  answered"
            )
            for name, code in codes:
                for n in args.ports:
                    f = flood_once(code, n, None if args.unsigned else key_file)
                    print(
                        f"{name[:12]:12} {n:6}  {f.idle_cpu:6.0f} %  {f.flood_s:7.1f}  "
                        f"{f.cpu:7.0f} %  {f.lag_start:6.2f} -> {f.lag_end:5.2f}  "
                        f"{f.to_attacker:11}  {'yes' if f.answered else 'NO'}",
                        flush=True,
                    )
        finally:
            if args.base:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                    check=False,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
