"""Helpers of the terminal UI's tests: apps on the embedded simulated vehicle or not
connected, the operator's state, waiting on it while the app runs, and a UDP relay that can
cut the link."""

from __future__ import annotations

import asyncio
import io
import math
import socket
import threading
import time

import pytest
from rich.console import Console

from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from groundstation.console.operator import Operator
from groundstation.tui.app import HummingbirdApp
from sim.server import ServerConfig


@pytest.fixture(autouse=True)
def brief_idle_waits(monkeypatch):
    """Pilot.press waits for the process to go idle (at most 1 s, twice per key); with the
    simulated vehicle in lockstep the process is never idle, so each key would cost 2 s.
    A short sleep lets the app handle the key just as well."""

    async def brief(min_sleep: float = 0.0, max_sleep: float = 1.0) -> None:
        await asyncio.sleep(0.02)

    monkeypatch.setattr("textual.app.wait_for_idle", brief)


def plain(renderable, width: int = 120) -> str:
    """What a rich renderable reads as, without styles."""
    console = Console(width=width, file=io.StringIO())
    console.print(renderable)
    return console.file.getvalue()


async def wait_for(pilot, condition, timeout: float = 30.0, what: str = "condition"):
    """Let the app run until `condition()` holds; fail after `timeout` wall seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return
        await pilot.pause(0.05)
    last = getattr(pilot.app, "last_action", None)
    pytest.fail(f"timed out waiting for {what}" + (f" (last action: {last})" if last else ""))


class Relay:
    """Forwards UDP between a ground station (which sends to `port`) and a vehicle's udpin
    port; while `cut` is set every datagram is dropped, both ways, while `cut_up` is set
    only what the ground station sends, while `cut_down` only what the vehicle sends."""

    def __init__(self, vehicle_port: int) -> None:
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs_side.bind(("127.0.0.1", 0))
        self.gcs_side.settimeout(0.05)
        self.port = self.gcs_side.getsockname()[1]
        self.vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_side.settimeout(0.05)
        self.cut = threading.Event()
        self.cut_up = threading.Event()
        self.cut_down = threading.Event()
        self._stop = threading.Event()
        self._gcs: tuple[str, int] | None = None
        self._threads = [
            threading.Thread(target=self._up, daemon=True),
            threading.Thread(target=self._down, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _up(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.gcs_side.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            self._gcs = addr
            if not (self.cut.is_set() or self.cut_up.is_set()):
                self.vehicle_side.sendto(data, self.vehicle)

    def _down(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.vehicle_side.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if self._gcs is not None and not (self.cut.is_set() or self.cut_down.is_set()):
                self.gcs_side.sendto(data, self._gcs)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(1.0)
        self.gcs_side.close()
        self.vehicle_side.close()


@pytest.fixture
def fast(tmp_path):
    """An app on the embedded simulated vehicle in fast mode, logging under tmp_path."""
    op = Operator(speed=math.inf, log_dir=tmp_path / "logs", sim=ServerConfig(seed=3))
    yield HummingbirdApp(op), op
    op.close()


@pytest.fixture
def offline():
    """An app that has not connected."""
    op = Operator(log_dir=None)
    yield HummingbirdApp(op, autoconnect=False), op
    op.close()


def tel(op):
    return op.state().telemetry


async def connected(pilot, op):
    await wait_for(pilot, lambda: op.connected and tel(op).mode is not None, 60, "connection")


async def airborne(pilot, op):
    await pilot.press("t", "t")  # the second confirms: the motors start
    await wait_for(
        pilot,
        lambda: (
            tel(op).landed == LandedState.IN_AIR
            and tel(op).mode == Px4Mode.LOITER
            and tel(op).pos_enu[2] > 2.5
        ),
        60,
        "the take-off",
    )
