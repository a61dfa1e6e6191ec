"""Wall time of a mission in fast mode (lockstep with the in-process simulated vehicle).

    python -m bench.mission_wall [missions/rectangle.toml]

Target (issue 4): the 140 s rectangle in under 5 s on this machine. The first run of a
session loads the simulator's compiled kernels; the figure is for the flight itself.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from groundstation.mission.runner import MissionRunner
from groundstation.mission.schema import load_mission
from groundstation.session import open_session
from sim.mavlink.server import ServerConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", nargs="?", default="missions/rectangle.toml", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    mission = load_mission(args.mission)
    for i in range(args.repeat):
        start = time.perf_counter()
        session = open_session(None, math.inf, sim=ServerConfig(seed=mission.vehicle.seed))
        connected = time.perf_counter()
        result = MissionRunner(mission, session).run()
        flown = time.perf_counter()
        session.close()
        print(
            f"run {i + 1}: {mission.name}, {result.flight_time:.0f} s of flight "
            f"({mission.duration:.0f} s of segments, plus take-off and landing): "
            f"{flown - connected:.2f} s wall ({result.flight_time / (flown - connected):.0f}x)"
            f", start-up {connected - start:.2f} s; {result.outcome.value}, "
            f"{'passed' if result.passed else 'FAILED'}"
        )


if __name__ == "__main__":
    main()
