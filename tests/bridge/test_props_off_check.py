"""The props-off check against the emulated LLP, unattended: a scripted person moves
the emulated frame and flips its switches as the prompts say. A vehicle like the model
passes every step, and the check file it writes is what the bridge loads; each way a real
vehicle may differ from what the bridge assumes (a flipped axis, a compass off, the other
gesture, more thrust per count, no command timeout, a serial switch that stays off) is
found by the step that looks for it."""

from __future__ import annotations

import math

import pytest

from asctec.packets import ACK_DESCRIPTOR
from bridge.check_file import CheckFile, load_check, save_check
from bridge.props_off_check import run_props_off_check
from bridge.props_off_person import Action
from bridge.props_off_rig import PropsOffRig
from bridge.safety import BridgeSafety
from common.param_schema import ParamError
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


def test_a_vehicle_like_the_model_passes_and_its_file_loads(tmp_path):
    check = props_off_check()
    assert check.problem() is None, steps(check)
    names = list(steps(check))
    assert names == [
        "link",
        "switch",
        "axes",
        "heading",
        "gesture",
        "zero-thrust yaw",
        "controller",
        "command stop",
        "hover",
    ]
    v = check.vehicle
    assert (v.axes, v.gesture, v.held_gesture_toggles) == ("ned", "sdk", False)
    assert v.flight_mode_on == 0x21 and v.flight_mode_off == 0x01 and v.ack_code == ACK_DESCRIPTOR
    assert 0.3 <= v.start_time <= 1.0 and v.status_lag >= v.start_time
    assert v.zero_thrust_yaw == 1900
    assert v.command_timeout == pytest.approx(0.5, abs=0.1)
    assert abs(v.heading_offset_deg) < 2.0
    hover_by_model = 0.31 * 4095  # the model hovers at about 31 % of its maximum thrust
    assert v.hover_thrust == pytest.approx(hover_by_model, rel=0.05)
    path = tmp_path / "hb.toml"
    save_check(check, path)
    assert load_check(path) == check


def test_each_way_a_vehicle_differs_is_found():
    check = props_off_check(
        told_gesture="sdk",
        flip="roll",
        heading_offset_deg=25.0,
        gesture="toggle-positive",
        thrust_scale=1.14,
        command_timeout=None,
    )
    found = steps(check)
    assert not found["axes"][0] and "match no known firmware" in found["axes"][1]
    assert not found["heading"][0] and "+25 deg" in found["heading"][1]
    assert found["gesture"][0] and "detected toggle-positive, not sdk" in found["gesture"][1]
    assert check.vehicle.gesture == "toggle-positive"
    assert not found["command stop"][0] and "for ever" in found["command stop"][1]
    assert "TX wire pulled: NOT idle" in found["command stop"][1]
    assert check.vehicle.command_timeout is None
    # 14 % more thrust per count: the pilot's hover takes 1/1.14 of the model's counts
    assert check.vehicle.hover_thrust == pytest.approx(0.31 * 4095 / 1.14, rel=0.05)
    assert "props-off check failed at 'axes'" in check.problem()


def test_a_serial_switch_that_stays_off_stops_the_check():
    check = props_off_check(serial_switch=False)
    found = steps(check)
    assert not found["switch"][0] and "serial switch off" in found["switch"][1]
    assert list(found) == ["link", "switch"] and "check stopped" in found["switch"][1]
    assert check.problem().startswith("props-off check failed at 'switch'")


def test_a_bad_check_file_is_named_in_one_line(tmp_path):
    bad = tmp_path / "hb.toml"
    bad.write_text('[vehicle]\naxes = "enu"\n')
    with pytest.raises(ParamError, match=r"hb.toml: vehicle.axes = 'enu': must be one of"):
        load_check(bad)
    bad.write_text("[vehicel]\n")
    with pytest.raises(ParamError, match="unknown table \\[vehicel\\]"):
        load_check(bad)
    bad.write_text('[vehicle]\n[[step]]\nname = "link"\n')
    with pytest.raises(ParamError, match=r"\[\[step\]\] 1: needs name, passed and note"):
        load_check(bad)


def test_a_failed_props_off_check_refuses_the_arm():
    check = props_off_check(serial_switch=False)
    line = ModelledLine(safety=BridgeSafety(check))
    try:
        assert line.run(10, lambda: line.backend.estimator.initialized)
        line.run(1)
        problem = line.backend.state().vehicle_problem
        assert problem.startswith("props-off check failed at 'switch'")
    finally:
        line.close()


class PilotWithSwitchOn(ScriptedPerson):
    """Takes off with the R/C but leaves the serial switch on."""

    def do(self, action: Action) -> None:
        if action == Action.PILOT_HOVER:
            self.actions.append(action)
            self.llp.pilot_takeoff(1.5)
            return
        super().do(action)


def test_the_hover_needs_the_serial_switch_off_and_sends_no_gesture():
    line = ModelledLine()
    try:
        rig = PropsOffRig(line.link, wait=line.run, clock=lambda: line.now)
        line.attach(rig, 20.0)
        check = run_props_off_check(rig, PilotWithSwitchOn(line), name="emulated", baud=57600)
        found = steps(check)
        assert not found["hover"][0] and "serial switch was on" in found["hover"][1]
        assert line.llp.cmd.ctrl == 0  # hands off to the end: no stop gesture in the air
        assert line.vehicle.armed or line.vehicle.landed
    finally:
        line.close()
