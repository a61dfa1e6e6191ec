"""Setpoint streamer timing in real time: 60 s at 50 Hz to the simulated vehicle (its own
process, `groundstation sim`), with a CPU hog on the other core.

    python -m bench.streamer_jitter [--seconds 60] [--rate 50] [--no-hog]

Prints the interval error (actual interval between two setpoints minus the period)
p50/p99/max, the lateness of sends against their deadlines, the drift (the last send's
lateness: 0 means on schedule), the count, and the ground station process's CPU use.
Targets (issue 4): p99 < 2 ms, drift 0, CPU < 5 % of one core.
"""

from __future__ import annotations

import argparse
import time

from bench.jitter import cpu_seconds, free_port, report, start_hog, start_vehicle
from groundstation.flight.clock import WallClock
from groundstation.flight.streamer import SetpointStreamer
from groundstation.link.vehicle_link import VehicleLink
from groundstation.trajectories import Hover


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="at most 60")
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--no-hog", action="store_true")
    args = parser.parse_args()
    port = free_port()
    vehicle = start_vehicle(port)
    hog = None if args.no_hog else start_hog()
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
        report(
            streamer.lateness(),
            args.rate,
            wall,
            streamer.skipped,
            {"ground station (link reader, heartbeat, streamer)": cpu},
            hog is not None,
        )
        link.close()
    finally:
        vehicle.terminate()
        vehicle.wait()
        if hog:
            hog.kill()


if __name__ == "__main__":
    main()
