"""Real-time factor of the simulated Hummingbird: full model, sensors, estimator and all
onboard loops at 1 kHz, headless; one vehicle, then batches of N stepped together.

    python -m bench.sim_speed [--seconds 60] [--sizes 1 10 100 1000]

Targets (issue 11): one vehicle at least 1000x real time with setpoints at 50 Hz; a batch of
N = 1000 at least 2,000 vehicle-seconds per wall second (goal 20,000), memory under 1 GB.
Setpoints are computed before the timing starts (the ground station's cost is not the
simulator's). The first call compiles or loads the kernels (not timed).
"""

from __future__ import annotations

import argparse
import math
import resource
import time

import numpy as np

from sim.batch import VehicleBatch
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def circle(t: float) -> np.ndarray:
    w = 0.65 / 3.0
    return local_setpoint(
        pos=(3 * math.cos(w * t) - 3, 3 * math.sin(w * t), 3.0),
        vel=(-0.65 * math.sin(w * t), 0.65 * math.cos(w * t), 0.0),
        yaw=0.0,
    )


def vehicles(n: int, model: str = "full") -> list[SimVehicle]:
    return [SimVehicle(seed=i, model=model, position=(0, 0, 3), airborne=True) for i in range(n)]


def rtf(sim: SimVehicle | VehicleBatch, seconds: float, chunk: int) -> float:
    """Simulated seconds per wall second, setpoints changing every `chunk` steps."""
    setpoints = [circle(i * chunk * 1e-3) for i in range(int(seconds * 1000 / chunk))]
    sim.set_setpoint(setpoints[0])
    sim.step(1)
    start = time.perf_counter()
    for sp in setpoints:
        sim.set_setpoint(sp)
        sim.step(chunk)
    return seconds / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 100, 1000])
    args = parser.parse_args()
    s = args.seconds
    rtf(SimVehicle(position=(0, 0, 3), airborne=True), 0.1, 20)  # compile or load
    rtf(SimVehicle(model="reduced", position=(0, 0, 3), airborne=True), 0.1, 20)
    rtf(VehicleBatch(vehicles(2)), 0.1, 20)
    one = rtf(vehicles(1)[0], s, 20)
    print(f"one vehicle, setpoints at 50 Hz : {one:7.0f}x real time")
    print(f"one vehicle, 1 s chunks         : {rtf(vehicles(1)[0], s, 1000):7.0f}x real time")
    reduced = rtf(vehicles(1, "reduced")[0], s, 20)
    print(f"reduced model, setpoints 50 Hz  : {reduced:7.0f}x real time")
    for n in args.sizes:
        seconds = max(1.0, s * min(1.0, 10.0 / n))  # the same work for a fair comparison
        rate = rtf(VehicleBatch(vehicles(n)), seconds, 20) * n
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(
            f"batch of {n:5d}, 50 Hz          : {rate:7.0f} vehicle-s per s "
            f"({rate / one:4.2f}x one vehicle's), peak memory {rss:.0f} MB"
        )


if __name__ == "__main__":
    main()
