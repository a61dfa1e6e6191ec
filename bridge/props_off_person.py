"""Whoever stands at the frame during the props-off check: what they are asked to do
(`Action`, the words they read), and who they are (`Person`): someone at this terminal
(`TerminalPerson`), or nobody (`AbsentPerson`, for `--yes`: the steps that need hands fail).
Tests script one.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import Protocol

from bridge.props_off_rig import CheckAbort

__all__ = ["AbsentPerson", "Action", "Person", "TerminalPerson"]


class Action(Enum):
    """What the person is asked to do, with the words they read."""

    PROPS_OFF = "Take the propellers OFF. Power the vehicle, R/C on, frame level on the bench."
    SERIAL_ON = "R/C: serial switch ON (channel 5), flight-mode switch to ACC (attitude)."
    SERIAL_OFF = "R/C: serial switch OFF."
    MODE_GPS = "R/C: flight-mode switch to GPS (serial switch ON)."
    LEVEL = "Hold the frame level, nose pointing as it was."
    NOSE_DOWN = "Tilt the frame NOSE DOWN by about 20 degrees and hold it."
    RIGHT_DOWN = "Tilt the frame RIGHT SIDE DOWN by about 20 degrees and hold it."
    LEFT_DOWN = "Tilt the frame LEFT SIDE DOWN by about 10 degrees and hold it."
    TURN_CW = "Turn the frame CLOCKWISE (seen from above) by about 90 degrees, level."
    RC_YAW_RIGHT = "R/C: hold the YAW stick half way to the RIGHT (clockwise) until told."
    RC_YAW_CENTRE = "R/C: let the YAW stick go back to the centre."
    NORTH = "Point the nose NORTH (by a compass), level."
    EAST = "Point the nose EAST, level."
    SOUTH = "Point the nose SOUTH, level."
    WEST = "Point the nose WEST, level."
    STAND_CLEAR = "Stand clear: the motors will be started (props off)."
    PULL_TX = "Pull the TX wire (host to vehicle) now, for 3 s, then put it back."
    PILOT_HOVER = (
        "PROPS ON. Pilot: take off with the R/C (serial switch OFF) and hover steadily at 1-2 m "
        "for 15 s; the bridge only listens."
    )
    PILOT_LAND = "Pilot: land and stop the motors."


class Person(Protocol):
    """Whoever stands at the frame."""

    def do(self, action: Action) -> None:
        """Do `action`; return when it is done."""

    def ask(self, question: str) -> bool | None:
        """A yes/no question about what they saw (None: no answer)."""

    def say(self, text: str) -> None:
        """Tell them something (a result, a warning)."""


class TerminalPerson:
    """A person at this terminal: instructions printed, Enter when done."""

    def do(self, action: Action) -> None:
        """Print the instruction and wait for Enter (q quits)."""
        if self._read(f"\n>> {action.value}\n   Enter when done (q quits): ") == "q":
            raise CheckAbort("stopped by the person at the frame")

    def ask(self, question: str) -> bool | None:
        """Ask until the answer is y or n."""
        while True:
            answer = self._read(f"?? {question} [y/n] ")
            if answer in ("y", "n"):
                return answer == "y"
            if answer == "q":
                raise CheckAbort("stopped by the person at the frame")

    def say(self, text: str) -> None:
        """Print."""
        print(f"   {text}", flush=True)

    @staticmethod
    def _read(prompt: str) -> str:
        try:
            return input(prompt).strip().lower()
        except EOFError:
            raise CheckAbort("no one at the terminal (end of input): use --yes") from None
        except KeyboardInterrupt:
            raise CheckAbort("stopped with Ctrl-C") from None


class AbsentPerson:
    """Nobody at the frame (`--yes`): what needs hands is not done, questions go unanswered,
    so the steps that need a person fail and say so."""

    def __init__(self, say: Callable[[str], None] = print) -> None:
        self._say = say
        self.skipped: list[Action] = []

    def do(self, action: Action) -> None:
        """Note the action as not done."""
        self.skipped.append(action)
        self._say(f"   (nobody at the frame: not done) {action.value}")

    def ask(self, question: str) -> bool | None:
        """No answer."""
        return None

    def say(self, text: str) -> None:
        """Print."""
        self._say(f"   {text}")
