"""The props-off check against the emulated LLP, unattended: a scripted person moves
the emulated frame and flips its switches as the prompts say. A vehicle like the model
passes every step, and the check file it writes is what the bridge loads; each way a real
vehicle may differ from what the bridge assumes (a flipped axis, a compass off, the other
gesture, more thrust per count, no command timeout, a serial switch that stays off) is
found by the step that looks for it, as are an accelerometer of another scale or sign, a
tilt per stick count other than the assumed, and a reversed yaw stick."""

from __future__ import annotations

import pytest

from asctec.packets import ACK_DESCRIPTOR
from bridge.check_file import load_check, save_check
from bridge.props_off_check import run_props_off_check
from bridge.props_off_person import Action
from bridge.props_off_rig import PropsOffRig
from bridge.safety import BridgeSafety
from common.param_schema import ParamError
from tests.bridge.bridge_line import ModelledLine
from tests.bridge.scripted_check import ScriptedPerson, props_off_check, steps


def test_a_vehicle_like_the_model_passes_and_its_file_loads(tmp_path):
    check = props_off_check()
    assert check.problem() is None, steps(check)
    names = list(steps(check))
    assert names == [
        "link",
        "switch",
        "axes",
        "accelerometer",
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


@pytest.mark.parametrize(
    ("config", "seen"),
    [
        ({"acc_scale": 0.1}, "level: 0.10 g, not about 1 g"),  # 1000 counts a g
        ({"acc_flip": "z"}, "level: 180 deg from up"),
        ({"acc_flip": "xy"}, "nose down: 40 deg from up"),
    ],
    ids=["scale", "z-sign", "xy-signs"],
)
def test_an_accelerometer_with_another_scale_or_sign_is_found(config, seen):
    # read as the bridge assumes, it would pin the hover estimate and climb away
    found = steps(props_off_check(**config))
    assert not found["accelerometer"][0] and seen in found["accelerometer"][1]


@pytest.mark.parametrize(("scale", "passed"), [(1.5, True), (0.5, False), (2.5, False)])
def test_the_tilt_per_stick_count_is_measured_and_kept(scale, passed):
    check = props_off_check(stick_scale=scale)
    ok, note = steps(check)["controller"]
    assert ok == passed, note
    assert check.vehicle.stick_scale == pytest.approx(scale, rel=0.02)
    assert f"tilt per stick count {scale:.2f} times" in note


def test_a_reversed_yaw_stick_is_found():
    ok, note = steps(props_off_check(yaw_stick_reversed=True))["controller"]
    assert not ok and "yaw: R/C right" in note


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
