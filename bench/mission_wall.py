"""Wall time of a mission in fast mode, against the code of another revision measured in the
same run: the flight alone (lockstep with the in-process simulated vehicle), the whole
`groundstation fly MISSION --speed max` command as a user runs it (a fresh interpreter:
imports, loading the cached kernels, the flight, the log), and the mission flown from the
terminal UI's operator process (`RemoteOperator`, its state polled ten times a second as the
UI redraws).

    python -m bench.mission_wall [missions/rectangle.toml] [--base 53abfd3] [--rounds 3]

The base revision is checked out beside the working tree; every figure is taken in a fresh
interpreter, the working tree's and the base's in turn, round after round, so that both see
the same machine. Printed: each round's figures, then the working tree's speed over the
base's (the median of the rounds' ratios). Target (issue 23): the whole command and the UI's
flight 1.55x 53abfd3 or more; beyond it, 2.5x. The first flight of a process loads the
simulator's compiled kernels; the flight alone is the process's second.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

WORKER = Path(__file__).resolve()
"""This file, run by path as the worker: with PYTHONPATH at either revision."""


def _imports() -> tuple[Any, Any, Any, Any, Any]:
    """(RemoteOperator, open_session, MissionRunner, load_mission, ServerConfig) of the code
    on the path: this checkout's modules, or 53abfd3's older layout."""
    # the code under test's, at either revision (not this file's)
    from groundstation.mission.runner import MissionRunner  # noqa: PLC0415
    from groundstation.mission.schema import load_mission  # noqa: PLC0415

    try:
        from groundstation.console.host import RemoteOperator  # noqa: PLC0415
        from groundstation.flight.session import open_session  # noqa: PLC0415
        from sim.server import ServerConfig  # noqa: PLC0415
    except ImportError:  # 53abfd3's layout
        mods = [
            importlib.import_module(name)
            for name in (
                "groundstation.operator_host",
                "groundstation.session",
                "sim.mavlink.server",
            )
        ]
        return (
            mods[0].RemoteOperator,
            mods[1].open_session,
            MissionRunner,
            load_mission,
            mods[2].ServerConfig,
        )
    return RemoteOperator, open_session, MissionRunner, load_mission, ServerConfig


def flight_alone(mission_path: Path) -> dict[str, float]:
    """The mission flown twice in this interpreter: the second flight's wall and flight
    seconds, and the first session's start-up."""
    _, open_session, MissionRunner, load_mission, ServerConfig = _imports()
    mission = load_mission(mission_path)
    out: dict[str, float] = {}
    for i in range(2):
        start = time.perf_counter()
        session = open_session(None, math.inf, sim=ServerConfig(seed=mission.vehicle.seed))
        connected = time.perf_counter()
        result = MissionRunner(mission, session).run()
        flown = time.perf_counter()
        session.close()
        if not result.passed:
            raise SystemExit(f"{mission.name} failed: {result.outcome}")
        if i == 0:
            out["startup"] = connected - start
        out["wall"], out["flight"] = flown - connected, result.flight_time
    return out


def ui_operator(mission_path: Path) -> dict[str, float]:
    """Wall and flight seconds of the mission flown by the UI's operator process."""
    RemoteOperator, _, _, load_mission, ServerConfig = _imports()
    mission = load_mission(mission_path)
    with tempfile.TemporaryDirectory() as logs:
        host = RemoteOperator(
            None, math.inf, sim=ServerConfig(seed=mission.vehicle.seed), log_dir=Path(logs)
        )
        try:
            host.api.connect()
            start = time.perf_counter()
            host.api.fly_mission_file(str(mission_path))
            # as the UI asks: only the track rows and messages new since the last call
            while (result := host.api.state(sys.maxsize, sys.maxsize).mission_result) is None:
                time.sleep(0.1)
            return {"wall": time.perf_counter() - start, "flight": result.flight_time}
        finally:
            host.shutdown()


def worker(code: Path, what: str, mission: Path) -> dict[str, float]:
    """`flight_alone` or `ui_operator` in a fresh interpreter on the code under `code`."""
    from bench.revision import measure  # noqa: PLC0415 (not the worker's)

    return measure(code, WORKER, [str(mission), "--measure", what], timeout=600)


def whole_command(code: Path, mission: Path) -> float:
    """Wall seconds of `groundstation fly MISSION --speed max` in a fresh interpreter."""
    from bench.revision import environment  # noqa: PLC0415 (not the worker's)

    with tempfile.TemporaryDirectory() as logs:
        start = time.perf_counter()
        command = ["fly", str(mission), "--speed", "max", "--log-dir", logs]
        subprocess.run(
            [sys.executable, "-m", "groundstation", *command],
            env=environment(code),
            cwd=code,
            stdout=subprocess.DEVNULL,
            check=True,
        )
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mission", nargs="?", default="missions/rectangle.toml", type=Path)
    parser.add_argument("--base", default="53abfd3", help="the revision to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--measure", help=argparse.SUPPRESS)  # the worker's own
    args = parser.parse_args()
    if args.measure:
        measure = flight_alone if args.measure == "alone" else ui_operator
        print(json.dumps(measure(args.mission)))
        return
    from bench.revision import ROOT, checkout  # noqa: PLC0415 (not the worker's)

    mission = args.mission if args.mission.is_absolute() else ROOT / args.mission
    items = ("alone", "command", "ui")
    ratios: dict[str, list[float]] = {what: [] for what in items}
    walls: dict[str, tuple[list[float], list[float]]] = {what: ([], []) for what in items}
    flights = [0.0, 0.0]
    with checkout(args.base) as base:
        print(f"working tree {ROOT} against {args.base} ({base}), {args.rounds} rounds")
        for code in (ROOT, base):  # the first run of a revision compiles its kernels
            whole_command(code, mission)
        for r in range(args.rounds):
            for what in items:
                rates = []
                texts = []
                for i, code in enumerate((ROOT, base)):
                    if what == "command":  # the same flight as the one alone
                        got = {"wall": whole_command(code, mission), "flight": flights[i]}
                    else:
                        got = worker(code, what, mission)
                    rates.append(got)
                if what == "alone":
                    flights = [got["flight"] for got in rates]
                for got in rates:
                    extra = f", start-up {got['startup']:.2f} s" if "startup" in got else ""
                    texts.append(f"{got['wall']:.2f} s{extra}")
                ratios[what].append(rates[1]["wall"] / rates[0]["wall"])
                walls[what][0].append(rates[0]["wall"])
                walls[what][1].append(rates[1]["wall"])
                print(
                    f"round {r + 1} {what:8}: {texts[0]} against {texts[1]} of wall"
                    f" ({ratios[what][-1]:.2f}x; {rates[0]['flight']:.0f} s of flight,"
                    f" {rates[0]['flight'] / rates[0]['wall']:.0f}x real time against"
                    f" {rates[1]['flight'] / rates[1]['wall']:.0f}x)",
                    flush=True,
                )
    print(f"working tree over {args.base} (wall ratio), median of {args.rounds} rounds:")
    names = {
        "alone": "the flight alone (a process's second)",
        "command": f"the whole `groundstation fly {args.mission} --speed max`",
        "ui": "from the terminal UI",
    }
    for what in items:
        print(
            f"  {names[what]}: {statistics.median(ratios[what]):.2f}x"
            f" (rounds {min(ratios[what]):.2f}-{max(ratios[what]):.2f}x;"
            f" best walls {min(walls[what][0]):.2f} s against {min(walls[what][1]):.2f} s,"
            f" {min(walls[what][1]) / min(walls[what][0]):.2f}x)"
        )


if __name__ == "__main__":
    main()
