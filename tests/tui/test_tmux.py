"""End to end, as a person would: the console in a real terminal (tmux), keys sent with
send-keys, the screen read with capture-pane. On the embedded simulated vehicle in fast mode:
take off, pick a rectangle in the form, fly it to its end, land, quit; then the flight's log
is on disk."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


class Terminal:
    """A tmux session running one command."""

    def __init__(self, command: str, width: int = 100, height: int = 30) -> None:
        self.name = f"hb-{time.monotonic_ns()}"
        subprocess.run(
            [
                "tmux",
                "new-session",
                "-d",
                "-s",
                self.name,
                "-x",
                str(width),
                "-y",
                str(height),
                command,
            ],
            check=True,
        )

    def keys(self, *keys: str) -> None:
        for key in keys:
            subprocess.run(["tmux", "send-keys", "-t", self.name, key], check=True)
            # a lone ESC is told from the start of an escape sequence by a pause after it
            time.sleep(0.6 if key == "Escape" else 0.15)

    def screen(self) -> str:
        done = subprocess.run(
            ["tmux", "capture-pane", "-p", "-t", self.name],
            capture_output=True,
            text=True,
            check=False,
        )
        return done.stdout

    def alive(self) -> bool:
        return (
            subprocess.run(
                ["tmux", "has-session", "-t", self.name], capture_output=True, check=False
            ).returncode
            == 0
        )

    def wait(self, *texts: str, timeout: float = 60.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            shown = self.screen()
            if all(t in shown for t in texts):
                return shown
            time.sleep(0.1)
        pytest.fail(f"the screen never showed {texts}; it shows:\n{self.screen()}")

    def close(self) -> None:
        subprocess.run(["tmux", "kill-session", "-t", self.name], capture_output=True, check=False)


def test_a_rectangle_flown_through_a_real_terminal(tmp_path):
    logs = tmp_path / "logs"
    root = Path(__file__).resolve().parents[2]
    term = Terminal(
        f"cd {root} && {sys.executable} -m groundstation --speed max "
        f"--log-dir {logs}; echo EXITED $?; sleep 30"
    )
    try:
        term.wait("LINK ok", "disarmed", "connected to system 1", timeout=90)
        term.keys("t", "t")  # the second confirms
        term.wait("AUTO.LOITER", "in air", timeout=60)
        term.keys("2", "Tab", "Enter", "Down", "Down", "Down", "Enter")
        term.wait("laps of a rectangle")
        term.keys("Tab", "4", "Tab", "3", "Escape")
        term.wait("✓ rectangle: ", "m of path")
        term.keys("s")
        term.wait("OFFBOARD", "rectangle", timeout=30)
        term.keys("4")
        term.wait("rectangle finished", timeout=120)
        term.keys("l")
        term.wait("disarmed", "on ground", timeout=120)
        term.keys("q")
        term.wait("EXITED 0", timeout=20)
    finally:
        term.close()
    flights = list(logs.glob("*-console"))
    assert len(flights) == 1
    summary = json.loads((flights[0] / "summary.json").read_text())
    assert summary["status"] == "disarmed"
    assert (flights[0] / "flight.tlog").stat().st_size > 50_000
