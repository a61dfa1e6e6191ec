"""`groundstation report` and `identify` on a 10-minute 50 Hz flight log.

    python -m bench.analysis_speed [--keep DIR]

Flies a 10-minute mission (speed steps along x and y, then four laps of the rectangle) in
fast mode once, then times, each three times: reading the log, `report` (metrics, checks,
six plots, report.md) and `identify --loop speed`, in this process and as the command a
user runs. Target (issue 10): each under 5 s on this machine.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from groundstation.analysis.flight_data import load_flight
from groundstation.analysis.flight_identification import identify_log
from groundstation.analysis.report import analyse, write_report

MISSION = """
name = "ten_minutes"
description = "bench: 10 minutes of flight at 50 Hz"
height = 3.0
[vehicle]
seed = 3
[[segment]]
type = "hover"
duration = 5
"""
for axis in ("x", "y", "x", "y", "x", "y"):
    MISSION += f"""
[[segment]]
type = "excite"
name = "steps {axis}"
axis = "{axis}"
signal = "steps"
amplitude = 0.5
period = 6
duration = 48
"""
MISSION += """
[[segment]]
type = "rectangle"
length = 7
width = 5
speed = 0.5
laps = 6
corners = "round"
corner_radius = 1.0
"""


def _time(what: str, run: Callable[[], object]) -> None:
    times = []
    for _ in range(3):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    print(f"{what:<34} {min(times):6.2f} s best, {max(times):6.2f} s worst of 3")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, help="fly into DIR and keep the log there")
    args = parser.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="analysis-speed-"))
    mission = work / "ten_minutes.toml"
    mission.parent.mkdir(parents=True, exist_ok=True)
    mission.write_text(MISSION, encoding="utf-8")
    logs = list(work.glob("logs/*/flight.tlog"))
    if not logs:
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "groundstation", "fly", str(mission), "--speed", "max",
             "--log-dir", str(work / "logs")],
            check=False, capture_output=True,
        )  # fmt: skip
        print(f"flown in {time.perf_counter() - start:.0f} s")
        logs = list(work.glob("logs/*/flight.tlog"))
    log = logs[0]
    data = load_flight(log)
    print(f"{log}: {log.stat().st_size / 1e6:.1f} MB, {data.end:.0f} s, {len(data.pos)} positions")
    _time("read the log", lambda: load_flight(log))
    _time("report (metrics, checks)", lambda: analyse([log]))
    _time("report with plots and report.md", lambda: write_report(analyse([log]), work / "rep"))
    _time("identify --loop speed", lambda: identify_log(log, "speed"))
    for cmd in (
        ["report", str(log), "--out", str(work / "rep")],
        ["identify", str(log), "--loop", "speed"],
    ):
        _time(
            f"groundstation {cmd[0]} (the command)",
            lambda cmd=cmd: subprocess.run(
                [sys.executable, "-m", "groundstation", *cmd], check=True, capture_output=True
            ),
        )


if __name__ == "__main__":
    main()
