"""Real-time factor of one simulated Hummingbird: full model, sensors, estimator and all
onboard loops at 1 kHz, headless (target: at least 100x on a 2-core machine).

    python -m bench.sim_speed [--seconds 140]

Prints simulated seconds per wall second for setpoints at 50 Hz (the ground station's rate),
for 1 s chunks, and for the reduced model. The first call compiles (not timed).
"""

from __future__ import annotations

import argparse
import math
import time

from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def circle(t: float):
    w = 0.65 / 3.0
    return local_setpoint(
        pos=(3 * math.cos(w * t) - 3, 3 * math.sin(w * t), 3.0),
        vel=(-0.65 * math.sin(w * t), 0.65 * math.cos(w * t), 0.0),
        yaw=0.0,
    )


def rtf(model: str, seconds: float, chunk: int) -> float:
    v = SimVehicle(seed=1, model=model, position=(0, 0, 3), airborne=True)
    v.set_setpoint(circle(0.0))
    v.step(1)
    n = int(seconds * 1000 / chunk)
    start = time.perf_counter()
    for i in range(n):
        v.set_setpoint(circle(i * chunk * 1e-3))
        v.step(chunk)
    return seconds / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=140.0)
    args = parser.parse_args()
    rtf("full", 0.1, 20)  # compile or load the kernels
    rtf("reduced", 0.1, 20)
    print(f"full model, setpoints at 50 Hz : {rtf('full', args.seconds, 20):7.0f}x real time")
    print(f"full model, 1 s chunks         : {rtf('full', args.seconds, 1000):7.0f}x real time")
    print(f"reduced model, setpoints 50 Hz : {rtf('reduced', args.seconds, 20):7.0f}x real time")


if __name__ == "__main__":
    main()
