"""Snapshot tests (pytest-textual-snapshot) of the main screen, the trajectory form and the
help screen at 80x24 and 120x40, on a still picture of a flight: an operator whose state is
canned, so the screens are the same at every run. Regenerate after a deliberate change of
the layout with `pytest tests/tui/test_snapshots.py --snapshot-update` and look at the SVGs.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import OperatorState
from groundstation.console.message_log import LogKind, LogLine
from groundstation.console.operator import Operator
from groundstation.flight.streamer import StreamStats
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import LinkState, LinkStatus
from groundstation.trajectories import Rectangle
from groundstation.tui.app import HummingbirdApp

SIZES = [(80, 24), (120, 40)]
NOON = time.mktime((2026, 12, 13, 12, 0, 0, 0, 0, -1))


class StillOperator(Operator):
    """An operator frozen 18 s into a rectangle, 3 m up, with a few messages."""

    def __init__(self) -> None:
        super().__init__(log_dir=None)
        home = np.array([1.0, 2.0, 0.0])
        rect = Rectangle((0.0, 0.0, 3.0), 4.0, 3.0, 0.5, corners="round", corner_radius=1.0)
        track = []
        for t in np.arange(0.0, 18.0, 0.1):
            ref = rect.sample(t).pos + home
            pos = rect.sample(t - 0.4).pos + home + np.array([0.02, -0.01, 0.01])
            track.append([t, *pos, *ref])
        ref = rect.sample(18.0)
        self._still = OperatorState(
            connected=True,
            link=LinkStatus(
                LinkState.CONNECTED, (1, 1), 12000, 3, 0.001, 0.42, 0.3, "udpout:127.0.0.1:14540"
            ),
            telemetry=VehicleTelemetry(
                sysid=1,
                mode=Px4Mode.OFFBOARD,
                armed=True,
                landed=LandedState.IN_AIR,
                pos_enu=np.array(track[-1][1:4]),
                vel_enu=np.array([0.41, 0.28, 0.0]),
                euler_enu=(math.radians(1.5), math.radians(-2.0), math.radians(0.3)),
                gps_fix=3,
                satellites=10,
                battery_voltage=12.2,
                battery_remaining=0.81,
                prearm_ok=True,
                home_enu=home.copy(),
            ),
            reference=type(ref)(ref.pos + home, ref.vel, ref.acc, ref.yaw),
            stream=StreamStats(2000, 0, 0, 0.00002, 0.0007, 0.0011, 0.0),
            streaming=True,
            trajectory="rectangle",
            paused=False,
            flight_time=52.0,
            clock=60.0,
            mission=None,
            mission_phase=None,
            mission_result=None,
            track_count=len(track),
            lockstep=False,
            home=home,
            progress=(18.0, rect.duration),
            planned=np.array(
                [rect.sample(t).pos + home for t in np.linspace(0, rect.duration, 200)]
            ),
        )
        self._track = np.array(track)
        self._lines = [
            LogLine(NOON + 10 * i, kind, text, sev)
            for i, (kind, text, sev) in enumerate(
                (
                    (LogKind.LINK, "connected to system 1 on udpout:127.0.0.1:14540", 6),
                    (LogKind.ACK, "take-off to 3 m: accepted", 6),
                    (LogKind.VEHICLE, "Takeoff detected", 6),
                    (LogKind.REFUSED, "start hover: not flying: take off first (t)", 4),
                    (LogKind.ACK, "offboard: accepted", 6),
                    (LogKind.INFO, "flying rectangle (27 s)", 6),
                )
            )
        ]

    @property
    def connected(self) -> bool:
        return True

    def state(self, track_since: int = 0, messages_since: int = 0) -> OperatorState:
        return dataclasses.replace(
            self._still,
            track=self._track[track_since:],
            messages=self._lines[messages_since:],
            message_count=len(self._lines),
        )


@pytest.fixture(autouse=True)
def utc(monkeypatch):
    """Message times read the same on every machine."""
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def still_app() -> HummingbirdApp:
    return HummingbirdApp(StillOperator(), autoconnect=False, refresh=3600.0)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_main_screen(snap_compare, size):
    assert snap_compare(still_app(), terminal_size=size)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_trajectory_form(snap_compare, size):
    async def rectangle_with_a_bad_radius(pilot):
        app = pilot.app
        app.query_one("#traj-kind").value = "rectangle"
        await pilot.pause()
        app.form.set_value("corner_radius", "3")
        await pilot.pause()
        app.redraw()
        await pilot.pause()

    assert snap_compare(
        still_app(), terminal_size=size, press=["2"], run_before=rectangle_with_a_bad_radius
    )


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_help_screen(snap_compare, size):
    assert snap_compare(still_app(), terminal_size=size, press=["question_mark"])
