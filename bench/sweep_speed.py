"""Runs per second of a sweep of the 140 s rectangle (Fig. 10), full model: on this
machine's processes and on a two-worker Dask LocalCluster.

    python -m bench.sweep_speed [--runs 40]

Each run is 145 s of flight (6 s from the boot through the take-off and the lead-in, then the
mission's 139 s path) with its own seed and speed-loop gain; the figure includes starting the
workers (spawned interpreters loading the simulator from its cache), not compiling it.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from distributed import Client, LocalCluster

from groundstation.sweep import runner
from groundstation.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
BEFORE_PATH = 6.0
"""[s] A run's boot, take-off and lead-in, flown before its path."""


def sweep_file(directory: Path, runs: int) -> Path:
    path = directory / "bench.toml"
    path.write_text(
        f'mission = "{ROOT / "missions" / "rectangle.toml"}"\nmodel = "full"\n'
        f'[grid]\n"controller.vel_p" = {{from = 0.18, to = 0.30, steps = {runs}}}\n'
    )
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    args = parser.parse_args()
    workers = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        sweep = load_sweep(sweep_file(Path(tmp), args.runs))
    seconds = (BEFORE_PATH + sweep.mission.duration) * len(sweep.runs)
    runner.run_local(runner.tasks_of(sweep, 1)[:1], 1, lambda n: None)  # load the kernels
    for label, count in (("one process", 1), (f"{workers} local processes", workers)):
        start = time.perf_counter()
        runner.run_local(runner.tasks_of(sweep, count), count, lambda n: None)
        wall = time.perf_counter() - start
        print(
            f"{label:22s}: {len(sweep.runs)} runs in {wall:5.1f} s: {len(sweep.runs) / wall:5.2f} "
            f"runs/s, {seconds / wall:6.0f} vehicle-s per s"
        )
    start = time.perf_counter()
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        runner.run_on_cluster(runner.tasks_of(sweep, 2), client, lambda n: None)
    wall = time.perf_counter() - start
    print(
        f"{'Dask LocalCluster, 2':22s}: {len(sweep.runs)} runs in {wall:5.1f} s: "
        f"{len(sweep.runs) / wall:5.2f} runs/s, {seconds / wall:6.0f} vehicle-s per s"
    )


if __name__ == "__main__":
    main()
