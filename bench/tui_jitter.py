"""Setpoint timing with the terminal UI running: the streamer jitter benchmark's figures
while the console (headless, in this process, as `groundstation` runs it) redraws its
status, telemetry and three live plots at 10 Hz, and its operator (in its own process)
streams a circle in real time to the simulated vehicle (a third process) and logs the
flight, with a CPU hog on the other core.

    python -m bench.tui_jitter [--seconds 40] [--no-hog] [--size 160x50]

Target (issue 5): lateness p99 < 2 ms, as without the UI.
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.jitter import cpu_seconds, free_port, report, start_hog, start_vehicle
from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from groundstation.console.host import RemoteOperator
from groundstation.tui.app import HummingbirdApp


async def until(condition: object, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise SystemExit(f"tui_jitter: timed out waiting for {what}")
        await asyncio.sleep(0.1)


async def fly(
    app: HummingbirdApp, op: RemoteOperator, seconds: float, hog: bool, operator_pid: int
) -> None:
    def tel() -> object:
        return op.api.state().telemetry

    await until(lambda: op.api.state().connected, 60, "the connection")
    await app.run_action("takeoff")
    await until(
        lambda: tel().mode == Px4Mode.LOITER and tel().landed == LandedState.IN_AIR,
        60,
        "the take-off",
    )
    app.query_one("#traj-kind").value = "circle"
    await asyncio.sleep(0.2)
    app.form.set_value("laps", "3")
    await asyncio.sleep(0.2)
    await app.run_action("start_pause")
    await until(lambda: tel().mode == Px4Mode.OFFBOARD, 20, "offboard")
    redraw, count = app.redraw, [0]

    def counted() -> None:
        redraw()
        count[0] += 1

    app.redraw = counted
    app.set_interval(app.refresh_period, counted)  # the measured timer (the app's own
    sent0 = op.api.state().stream.sent  # 10 Hz one keeps running too)
    skipped0 = op.api.state().stream.skipped
    cpu0 = cpu_seconds(), cpu_seconds(operator_pid)
    wall0 = time.monotonic()
    await asyncio.sleep(seconds)
    wall = time.monotonic() - wall0
    cpu = cpu_seconds() - cpu0[0], cpu_seconds(operator_pid) - cpu0[1]
    stream = op.api.state().stream
    lateness = np.asarray(op.api.stream_lateness(stream.sent - sent0))
    report(
        lateness,
        50.0,
        wall,
        stream.skipped - skipped0,
        {"UI process": cpu[0], "operator process": cpu[1]},
        hog,
    )
    print(
        f"UI redraws: {count[0] / wall:.1f} per second (the app's 10 Hz timer and a second "
        "one: twice the load)"
    )
    await app.run_action("land")
    await until(lambda: not tel().armed, 60, "the landing")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="at most 60")
    parser.add_argument("--no-hog", action="store_true")
    parser.add_argument("--size", default="160x50")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    port = free_port()
    vehicle = start_vehicle(port)
    hog = None if args.no_hog else start_hog()
    logs = Path(tempfile.mkdtemp(prefix="tui-jitter-"))
    op = RemoteOperator(f"udpout:127.0.0.1:{port}", log_dir=logs)
    app = HummingbirdApp(op.api)

    async def run() -> None:
        async with app.run_test(headless=True, size=(width, height)):
            await fly(app, op, args.seconds, hog is not None, op.pid)

    try:
        asyncio.run(run())
    finally:
        op.shutdown()
        vehicle.terminate()
        vehicle.wait()
        if hog:
            hog.kill()
    print(f"flight log: {next(logs.glob('*-console'), 'none')}")


if __name__ == "__main__":
    main()
