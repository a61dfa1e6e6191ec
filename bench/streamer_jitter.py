"""Setpoint streamer timing in real time: 60 s at 50 Hz to the simulated vehicle (its own
process, `groundstation sim`), with a CPU hog on the other core.

    python bench/streamer_jitter.py [--seconds 60] [--rate 50] [--no-hog]

Prints the interval error (actual interval between two setpoints minus the period)
p50/p99/max, the lateness of sends against their deadlines, the drift (the last send's
lateness: 0 means on schedule), the count, and the ground station process's CPU use.
Targets (issue 4): p99 < 2 ms, drift 0, CPU < 5 % of one core.
"""

from __future__ import annotations

import argparse
import os
import resource
import socket
import subprocess
import sys
import time

import numpy as np

from groundstation.clock import WallClock
from groundstation.link import VehicleLink
from groundstation.streamer import SetpointStreamer
from groundstation.trajectories import Hover

HOG = "import os\nos.sched_setaffinity(0, {%d})\nwhile True: pass\n"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--no-hog", action="store_true")
    args = parser.parse_args()
    port = free_port()
    vehicle = subprocess.Popen([sys.executable, "-m", "groundstation", "sim", "--mavlink",
                                f"udpin:127.0.0.1:{port}"], stdout=subprocess.DEVNULL)
    cores = sorted(os.sched_getaffinity(0))
    hog = None
    if not args.no_hog and len(cores) > 1:
        hog = subprocess.Popen([sys.executable, "-c", HOG % cores[-1]])
    try:
        link = VehicleLink(f"udpout:127.0.0.1:{port}")
        link.wait_connected(60.0)
        clock = WallClock()
        link.clock = clock
        streamer = SetpointStreamer(link, clock, args.rate)
        streamer.set_source(lambda t: Hover((0.0, 0.0, 3.0), 1.0).sample(t))
        cpu0, wall0 = cpu_seconds(), time.monotonic()
        streamer.start()
        time.sleep(args.seconds)
        streamer.stop()
        cpu, wall = cpu_seconds() - cpu0, time.monotonic() - wall0
        lateness = np.array(streamer._lateness)
        intervals = np.abs(np.diff(lateness)) * 1e3
        stats = streamer.stats()
        expected = int(args.seconds * args.rate)
        print(f"{stats.sent} setpoints in {args.seconds:g} s at {args.rate:g} Hz "
              f"(expected {expected} +-1), {stats.late} late > 1 ms, {stats.skipped} skipped"
              f"{'' if hog else ', no CPU hog'}")
        print(f"interval error: p50 {np.percentile(intervals, 50):.3f} ms, "
              f"p99 {np.percentile(intervals, 99):.3f} ms, max {intervals.max():.3f} ms")
        print(f"lateness:       p50 {stats.lateness_p50 * 1e3:.3f} ms, "
              f"p99 {stats.lateness_p99 * 1e3:.3f} ms, max {stats.lateness_max * 1e3:.3f} ms")
        print(f"drift: {stats.drift * 1e3:.3f} ms; ground station CPU: "
              f"{100 * cpu / wall:.1f} % of one core (link reader, heartbeat and streamer)")
        link.close()
    finally:
        vehicle.terminate()
        vehicle.wait()
        if hog:
            hog.kill()


if __name__ == "__main__":
    main()
