"""A scripted person at the emulated frame, for the props-off check's tests: it moves the
emulated frame and flips its switches as the prompts say; and the check run on an emulated
LLP set up as a test asks."""

from __future__ import annotations

import math

from bridge.check_file import CheckFile
from bridge.props_off_check import run_props_off_check
from bridge.props_off_person import Action
from bridge.props_off_rig import PropsOffRig
from tests.bridge.bridge_line import ModelledLine

HEADING_DEG = {Action.NORTH: 0.0, Action.EAST: 90.0, Action.SOUTH: 180.0, Action.WEST: 270.0}
TILTS = {
    Action.LEVEL: (0.0, 0.0),
    Action.NOSE_DOWN: (0.0, 20.0),
    Action.RIGHT_DOWN: (20.0, 0.0),
    Action.LEFT_DOWN: (-10.0, 0.0),
}


class ScriptedPerson:
    """Does what the prompts say to the emulated vehicle. A serial switch that was off when
    the person arrived is one that stays off (a broken switch or the wrong channel)."""

    def __init__(self, line: ModelledLine) -> None:
        self.llp = line.llp
        self.stuck_off = not self.llp.config.serial_switch
        self.actions: list[Action] = []
        self.said: list[str] = []

    def do(self, action: Action) -> None:
        self.actions.append(action)
        llp, cfg = self.llp, self.llp.config
        if action in (Action.SERIAL_ON, Action.MODE_GPS):
            cfg.serial_switch = not self.stuck_off
            cfg.flight_mode = "gps" if action == Action.MODE_GPS else "acc"
        elif action == Action.SERIAL_OFF:
            cfg.serial_switch = False
        elif action in TILTS:
            roll, pitch = TILTS[action]
            llp.hand = (math.radians(roll), math.radians(pitch), 0.0)
        elif action == Action.TURN_CW:
            llp.hand = (0.0, 0.0, math.radians(-90.0))
        elif action in (Action.RC_YAW_RIGHT, Action.RC_YAW_CENTRE):
            cfg.rc_yaw = 1000 if action == Action.RC_YAW_RIGHT else 0
        elif action in HEADING_DEG:
            true_yaw = llp.backend.state().euler_enu[2]
            llp.hand = (0.0, 0.0, math.radians(90.0 - HEADING_DEG[action]) - true_yaw)
        elif action == Action.PILOT_HOVER:
            cfg.serial_switch = False  # the pilot flies: the serial interface is off
            llp.pilot_takeoff(1.5)
        elif action == Action.PILOT_LAND:
            llp.pilot_land()

    def ask(self, question: str) -> bool | None:
        assert "TX wire" in question
        return not self.llp.serial_active  # the motors went back to the R/C (idle)

    def say(self, text: str) -> None:
        self.said.append(text)


def props_off_check(
    told_gesture: str = "sdk", told_axes: str = "ned", **config: object
) -> CheckFile:
    """The check as the bridge, told a gesture and axes, runs it on an emulated LLP
    (`config`: the emulator's `LlpConfig`)."""
    line = ModelledLine(**config)
    try:
        rig = PropsOffRig(line.link, wait=line.run, clock=lambda: line.now)
        line.attach(rig, 20.0)
        return run_props_off_check(
            rig,
            ScriptedPerson(line),
            name="emulated",
            baud=57600,
            axes=told_axes,
            gesture=told_gesture,
        )
    finally:
        line.close()


def steps(check: CheckFile) -> dict[str, tuple[bool, str]]:
    return {s.name: (s.passed, s.note) for s in check.steps}
