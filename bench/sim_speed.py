"""Speed of the simulated Hummingbird against the code of another revision, measured in the
same run: one full-model vehicle (sensors, estimator and every onboard loop at 1 kHz, its
setpoints at 50 Hz), and a batch of 1000 such vehicles on all the cores, with its memory.

    python -m bench.sim_speed [--base 53abfd3] [--rounds 3] [--seconds 300] [--sizes 1000]

The base revision is checked out beside the working tree; every figure is taken in a fresh
interpreter, the working tree's and the base's in turn, round after round, so that both see
the same machine (machines of one kind differ by several times, and a shared one from one
minute to the next). Printed: each round's figures, then the working tree's over the base's
(the median of the rounds' ratios). Targets (issue 23): the vehicle 3.0x 53abfd3 or more, the
batch of 1000 3.3x or more, under 1 GB. Setpoints are computed before the timing starts (the
ground station's cost is not the simulator's); the first step compiles or loads the kernels
(not timed).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import time
from pathlib import Path

import numpy as np

WORKER = Path(__file__).resolve()
"""This file, run by path as the worker: with PYTHONPATH at either revision, it imports
nothing of this repository but the simulator."""


def circle(t: float) -> np.ndarray:
    from sim.setpoint import local_setpoint  # noqa: PLC0415 (the code under test's)

    w = 0.65 / 3.0
    return local_setpoint(
        pos=(3 * math.cos(w * t) - 3, 3 * math.sin(w * t), 3.0),
        vel=(-0.65 * math.sin(w * t), 0.65 * math.cos(w * t), 0.0),
        yaw=0.0,
    )


def measure(what: str, seconds: float) -> dict[str, float]:
    """Simulated seconds per wall second of `what` ("vehicle", "reduced" or "batch N"),
    setpoints changing every 20 steps, in this interpreter; and its peak memory."""
    from sim.batch import VehicleBatch  # noqa: PLC0415
    from sim.vehicle import SimVehicle  # noqa: PLC0415

    kind, _, size = what.partition(" ")
    n = int(size or 1)
    model = "reduced" if kind == "reduced" else "full"
    fleet = [SimVehicle(seed=i, model=model, position=(0, 0, 3), airborne=True) for i in range(n)]
    sim = VehicleBatch(fleet) if kind == "batch" else fleet[0]
    chunk = 20
    setpoints = [circle(i * chunk * 1e-3) for i in range(int(seconds * 1000 / chunk))]
    sim.set_setpoint(setpoints[0])
    sim.step(1)  # compiles or loads the kernels
    start = time.perf_counter()
    for sp in setpoints:
        sim.set_setpoint(sp)
        sim.step(chunk)
    wall = time.perf_counter() - start
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"rate": seconds * n / wall, "rss_mb": rss}


def run(code: Path, what: str, seconds: float) -> dict[str, float]:
    """`measure` in a fresh interpreter on the code under `code`."""
    from bench.revision import measure  # noqa: PLC0415 (not the worker's)

    return measure(code, WORKER, ["--measure", what, "--seconds", str(seconds)], timeout=1800)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="53abfd3", help="the revision to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=300.0, help="simulated, one vehicle")
    parser.add_argument("--sizes", type=int, nargs="*", default=[1000], help="batches")
    parser.add_argument("--measure", help=argparse.SUPPRESS)  # the worker's own
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure(args.measure, args.seconds)))
        return
    from bench.revision import ROOT, checkout  # noqa: PLC0415 (not the worker's)

    # a batch of n steps n times the vehicles: its simulated time shrinks to keep the work
    # within a minute a round
    items = [("vehicle", args.seconds), ("reduced", args.seconds)] + [
        (f"batch {n}", max(1.0, args.seconds * min(1.0, 5.0 / n))) for n in args.sizes
    ]
    ratios: dict[str, list[float]] = {what: [] for what, _ in items}
    rss: dict[str, dict[str, float]] = {what: {} for what, _ in items}
    with checkout(args.base) as base:
        print(f"working tree {ROOT} against {args.base} ({base}), {args.rounds} rounds")
        for what, _ in items:  # the first run of a revision compiles its kernels
            run(ROOT, what, 0.1)
            run(base, what, 0.1)
        for r in range(args.rounds):
            for what, seconds in items:
                new, old = run(ROOT, what, seconds), run(base, what, seconds)
                ratios[what].append(new["rate"] / old["rate"])
                rss[what] = {"new": new["rss_mb"], "old": old["rss_mb"]}
                unit = "x real time" if what in ("vehicle", "reduced") else "vehicle-s per s"
                print(
                    f"round {r + 1} {what:12}: {new['rate']:8.0f} against {old['rate']:8.0f}"
                    f" {unit} ({ratios[what][-1]:.2f}x), peak memory {new['rss_mb']:.0f} MB"
                    f" against {old['rss_mb']:.0f} MB",
                    flush=True,
                )
    print(f"working tree over {args.base}, median of {args.rounds} rounds:")
    for what, _ in items:
        print(
            f"  {what:12}: {statistics.median(ratios[what]):.2f}x"
            f" (rounds {min(ratios[what]):.2f}-{max(ratios[what]):.2f}x),"
            f" peak memory {rss[what]['new']:.0f} MB (base {rss[what]['old']:.0f} MB)"
        )


if __name__ == "__main__":
    main()
