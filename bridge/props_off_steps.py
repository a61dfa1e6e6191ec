"""The props-off check's run (`CheckRun`: what its steps found so far) and its steps that
turn no motor: the link, the serial and flight-mode switches, the IMU's axes, the
accelerometer, the compass.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from asctec import units
from asctec.gesture import Gesture
from asctec.packets import ImuCalcData, LLStatus
from bridge.check_file import StepResult
from bridge.llp_mode import SERIAL_ENABLED, describe, mode_problem
from bridge.props_off_person import Action, Person
from bridge.props_off_rig import CheckAbort, PropsOffRig
from sim.rotation import rot_from_euler

__all__ = ["CheckRun", "accelerometer", "axes", "heading", "link", "switch"]

TILT_SEEN = 10.0
"""Degrees a hand tilt (asked for about 20) must show."""
HEADING_TOLERANCE = 10.0
"""Degrees of compass error the check accepts."""
HEADINGS = {Action.NORTH: 0.0, Action.EAST: 90.0, Action.SOUTH: 180.0, Action.WEST: 270.0}
ACC_SIZE = (0.8, 1.2)
"""[g] The specific force a frame held still may read: its scale."""
ACC_ANGLE = 15.0
"""Degrees the specific force may point away from up as the attitude reports it: its signs."""


@dataclass
class CheckRun:
    """What the steps found so far."""

    rig: PropsOffRig
    person: Person
    axes: units.Axes
    gesture: Gesture
    found: dict[str, object] = field(default_factory=dict)
    steps: list[StepResult] = field(default_factory=list)
    props_on: bool = False
    """From the hover step on: nothing but hands-off goes out (no gesture, ever)."""

    def result(self, name: str, passed: bool, note: str) -> None:
        self.steps.append(StepResult(name, passed, note))
        self.person.say(f"{'PASS' if passed else 'FAIL'} {name}: {note}")

    def attitude(self, settle: float = 0.5) -> tuple[float, float, float]:
        """(roll, pitch, yaw) [deg, ENU/FLU] in the axes found so far, after `settle`."""
        self.rig.wait(settle)
        p = self.rig.latest(ImuCalcData)
        if p is None:
            raise CheckAbort("no IMU_CALCDATA from the LLP")
        r, q, y = units.attitude_from_llp(p.angle_nick, p.angle_roll, p.angle_yaw, self.axes)
        return math.degrees(r), math.degrees(q), math.degrees(y)

    def raw_angles(self, settle: float = 0.5) -> tuple[float, float, float]:
        """(nick, roll, yaw) [deg] as the LLP reports them."""
        self.rig.wait(settle)
        p = self.rig.latest(ImuCalcData)
        if p is None:
            raise CheckAbort("no IMU_CALCDATA from the LLP")
        return p.angle_nick / units.ANGLE, p.angle_roll / units.ANGLE, p.angle_yaw / units.ANGLE


def link(c: CheckRun) -> None:
    """Frames come, and the LLP's acknowledge byte."""
    rig = c.rig
    c.person.do(Action.PROPS_OFF)
    seen = rig.until(
        3.0,
        lambda: (
            rig.latest(ImuCalcData) is not None
            and rig.latest(LLStatus) is not None
            and rig.link.ack_code is not None
        ),
    )
    if seen is None:
        frames = rig.link.counters.frames
        raise CheckAbort(
            "no telemetry from the LLP within 3 s (baud? port?)"
            if frames == 0
            else "telemetry, but no IMU_CALCDATA, LL_STATUS and acknowledge"
        )
    c.found["ack_code"] = rig.link.ack_code
    c.result("link", True, f"frames, acknowledge byte {rig.link.ack_code:#04x}")


def _flight_mode(c: CheckRun, action: Action) -> int:
    """flightMode once the person has done `action` (a switch) and it has settled."""
    c.person.do(action)
    c.rig.wait(1.0)
    return c.rig.status().flight_mode


def switch(c: CheckRun) -> None:
    """flightMode with the serial switch on (acc mode), off, and in GPS mode."""
    rig = c.rig
    on = _flight_mode(c, Action.SERIAL_ON)
    off = _flight_mode(c, Action.SERIAL_OFF)
    gps = _flight_mode(c, Action.MODE_GPS)
    _flight_mode(c, Action.SERIAL_ON)
    c.found["flight_mode_on"], c.found["flight_mode_off"] = on & 0xFFFF, off & 0xFFFF
    problems = []
    if mode_problem(on) is not None:
        problems.append(f"switch on, acc: {describe(on)} ({mode_problem(on)})")
    if off & SERIAL_ENABLED:
        problems.append(f"switch off reads {describe(off)}")
    if mode_problem(gps) is None:
        problems.append(f"GPS mode reads {describe(gps)}: the bridge could not tell it")
    seen = f"on {on & 0xFFFF:#06x}, GPS {gps & 0xFFFF:#06x}, off {off & 0xFFFF:#06x}"
    c.result("switch", not problems, "; ".join(problems) or seen)
    if mode_problem(rig.status().flight_mode) is not None:
        raise CheckAbort("the LLP is not in acc mode with the serial switch on: cannot go on")


def axes(c: CheckRun) -> None:
    """The signs of nick, roll and yaw against hand tilts: the firmware's axis convention."""
    c.person.do(Action.LEVEL)
    n0, r0, y0 = c.raw_angles()
    c.person.do(Action.NOSE_DOWN)
    nick = c.raw_angles()[0] - n0
    c.person.do(Action.RIGHT_DOWN)
    roll = c.raw_angles()[1] - r0
    c.person.do(Action.LEVEL)
    c.person.do(Action.TURN_CW)
    turn = (c.raw_angles()[2] - y0 + 180.0) % 360.0 - 180.0
    c.person.do(Action.LEVEL)
    seen = f"nose down: nick {nick:+.0f}, right down: roll {roll:+.0f}, clockwise: yaw {turn:+.0f}"
    if min(abs(nick), abs(roll), abs(turn)) < TILT_SEEN:
        c.result("axes", False, f"a movement did not show ({seen} deg)")
        return
    # "ned": nose down is a negative nick, right down a positive roll; "ccny" both negated;
    # either way the yaw counts grow clockwise
    votes = {"ned" if nick < 0 else "ccny", "ned" if roll > 0 else "ccny"}
    if len(votes) != 1 or turn < 0:
        c.result("axes", False, f"the signs match no known firmware ({seen} deg)")
        return
    found = cast(units.Axes, votes.pop())
    note = f"{found} ({seen} deg)"
    if found != c.axes:
        note += f"; detected {found}, not {c.axes} as given"
    c.axes = found
    c.result("axes", True, note)


def accelerometer(c: CheckRun) -> None:
    """The accelerometer held still, level and in the two tilt poses: about 1 g, pointing up
    as the IMU's attitude says (acc_z near -1 g level, acc_x and acc_y with the tilt). A
    wrong sign or scale would teach the hover thrust estimate a wrong thrust: a climb."""
    problems, seen = [], []
    for action in (Action.LEVEL, Action.NOSE_DOWN, Action.RIGHT_DOWN):
        c.person.do(action)
        c.rig.wait(0.5)
        p = c.rig.latest(ImuCalcData)
        if p is None:
            raise CheckAbort("no IMU_CALCDATA from the LLP")
        f = units.specific_force_from_llp(p.acc_x_calib, p.acc_y_calib, p.acc_z_calib, c.axes)
        att = units.attitude_from_llp(p.angle_nick, p.angle_roll, p.angle_yaw, c.axes)
        up = rot_from_euler(*att).T @ np.array([0.0, 0.0, 1.0])  # up, in the body frame
        size = float(np.linalg.norm(f)) / units.G
        off = math.degrees(
            math.acos(max(-1.0, min(1.0, float(f @ up) / max(size * units.G, 1e-9))))
        )
        what = action.name.lower().replace("_", " ")
        seen.append(f"{what} {size:.2f} g, {off:.0f} deg off")
        if not ACC_SIZE[0] <= size <= ACC_SIZE[1]:
            problems.append(f"{what}: {size:.2f} g, not about 1 g (a scale not 10000 a g?)")
        elif off > ACC_ANGLE:
            problems.append(f"{what}: {off:.0f} deg from up (an axis with the other sign?)")
    c.person.do(Action.LEVEL)
    c.result("accelerometer", not problems, "; ".join(problems) or ", ".join(seen))


def heading(c: CheckRun) -> None:
    """The compass at four headings: its mean error and spread."""
    errors = []
    for action, truth in HEADINGS.items():
        c.person.do(action)
        yaw = c.attitude()[2]
        errors.append((90.0 - yaw - truth + 180.0) % 360.0 - 180.0)
    c.person.do(Action.LEVEL)
    offset = statistics.fmean(errors)
    spread = max(errors) - min(errors)
    c.found["heading_offset_deg"] = round(offset, 1)
    ok = abs(offset) <= HEADING_TOLERANCE and spread <= 2 * HEADING_TOLERANCE
    c.result(
        "heading",
        ok,
        f"compass off by {offset:+.0f} deg on average, {spread:.0f} deg spread "
        f"(within {HEADING_TOLERANCE:g} accepted)",
    )
