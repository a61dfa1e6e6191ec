"""Wall time of a mission in fast mode: the flight alone (lockstep with the in-process
simulated vehicle), the whole `groundstation fly MISSION --speed max` command as a user
runs it (a fresh interpreter: imports, loading the cached kernels, the flight, the log), and
the mission flown from the terminal UI's operator process (`RemoteOperator`, its state
polled ten times a second as the UI redraws).

    python -m bench.mission_wall [missions/rectangle.toml] [--repeat 3]

Target (issue 11): 60x real time for the whole process, that is under about 2.6 s for the
155 s rectangle on this machine. The first flight of a process loads the simulator's
compiled kernels; its start-up is the larger one.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from groundstation.console.host import RemoteOperator
from groundstation.flight.session import open_session
from groundstation.mission.runner import MissionRunner
from groundstation.mission.schema import load_mission
from sim.server import ServerConfig


def whole_command(mission: Path) -> float:
    """Wall seconds of `groundstation fly MISSION --speed max` in a fresh interpreter."""
    with tempfile.TemporaryDirectory() as logs:
        start = time.perf_counter()
        command = ["fly", str(mission), "--speed", "max", "--log-dir", logs]
        subprocess.run(
            [sys.executable, "-m", "groundstation", *command],
            stdout=subprocess.DEVNULL,
            check=True,
        )
        return time.perf_counter() - start


def ui_operator(mission: Path, seed: int) -> tuple[float, float]:
    """(wall seconds of the mission, flight seconds) flown by the UI's operator process."""
    with tempfile.TemporaryDirectory() as logs:
        host = RemoteOperator(None, math.inf, sim=ServerConfig(seed=seed), log_dir=Path(logs))
        try:
            host.api.connect()
            start = time.perf_counter()
            host.api.fly_mission_file(str(mission))
            # as the UI asks: only the track rows and messages new since the last call
            while (result := host.api.state(sys.maxsize, sys.maxsize).mission_result) is None:
                time.sleep(0.1)
            return time.perf_counter() - start, result.flight_time
        finally:
            host.shutdown()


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
            f"{'passed' if result.passed else 'FAILED'}",
            flush=True,
        )
        wall = whole_command(args.mission)
        print(
            f"       the whole `groundstation fly {args.mission} --speed max`: {wall:.2f} s "
            f"({result.flight_time / wall:.0f}x)",
            flush=True,
        )
        wall, flown_s = ui_operator(args.mission, mission.vehicle.seed)
        print(f"       from the terminal UI: {wall:.2f} s ({flown_s / wall:.0f}x)", flush=True)


if __name__ == "__main__":
    main()
