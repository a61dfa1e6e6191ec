"""The props-off check of a real Hummingbird: what only the vehicle can tell, asked of it
step by step with a person at the frame, written to a check file the bridge loads
(`bridge.check_file`).

`run_props_off_check(rig, person, ...)` runs the steps in order; each prompts the `person`
(`bridge.props_off_person`) for what hands must do (tilt the frame, flip a switch) and
measures what the LLP reports through the `rig` (`bridge.props_off_rig`):
- link: frames, the acknowledge byte;
- switch: flightMode with the serial switch on (acc mode), off, and in GPS mode;
- axes: the signs of roll, pitch and yaw against hand tilts, which give the firmware's axis
  convention (or none: a firmware that matches neither is refused);
- accelerometer: about 1 g, pointing up as the attitude says, level and tilted (its scale
  and signs);
- heading: the compass at four headings;
- gesture: which stick gesture starts and stops the motors, how long `motors_on` and
  `flying` take to show it, and whether a gesture held on toggles again;
- zero-thrust yaw: thrust 0 with yaw at 1700, 1800, 1900 keeps the motors running?
- controller: a stick command moves CONTROLLER_OUTPUT the way a hand tilt the other way
  does (the stick signs, which the IMU signs cannot show), the command that levels the
  output under a hand tilt gives the tilt per stick count (K_stick), and the serial yaw
  stick moves it the way the R/C's does (its sign);
- command stop: what the LLP does when commands stop (the process stalls), and when the
  TX wire is pulled (the person watches);
- hover (props on, optional): the thrust of an R/C hover, from RC_DATA while the pilot
  hovers and the bridge only listens.
The first five turn no motor (`bridge.props_off_steps`), the rest do
(`bridge.props_off_motors`).
"""

from __future__ import annotations

import contextlib
from dataclasses import replace
from datetime import UTC, datetime

from asctec import units
from asctec.gesture import Gesture
from bridge import props_off_motors as motors
from bridge import props_off_steps as steps
from bridge.check_file import CheckFile, VehicleCheck
from bridge.props_off_person import Person
from bridge.props_off_rig import HANDS_OFF, CheckAbort, PropsOffRig
from bridge.props_off_steps import CheckRun

__all__ = ["STEPS", "run_props_off_check"]

STEPS = (
    steps.link,
    steps.switch,
    steps.axes,
    steps.accelerometer,
    steps.heading,
    motors.gesture,
    motors.zero_thrust_yaw,
    motors.controller,
    motors.command_stop,
)
"""The steps with the props off, in order; the hover, props on, comes last."""


def run_props_off_check(
    rig: PropsOffRig,
    person: Person,
    *,
    name: str,
    baud: int,
    axes: units.Axes = "ned",
    gesture: Gesture = "sdk",
    hover: bool = True,
) -> CheckFile:
    """Every step in order (the hover last, props on, if `hover`). A step that makes going on
    pointless (`CheckAbort`: no link, no start, the person quit) ends the check as a failed
    step; the motors are stopped at the end whatever happened."""
    c = CheckRun(rig, person, axes, gesture)
    try:
        for step in (*STEPS, motors.hover) if hover else STEPS:
            step(c)
    except KeyboardInterrupt:
        c.result(step.__name__.replace("_", " "), False, "check stopped: Ctrl-C")
    except CheckAbort as exc:
        name = step.__name__.replace("_", " ")
        note = f"check stopped: {exc}"
        if c.steps and c.steps[-1].name == name:  # the step gave its verdict, then stopped
            note = f"{c.steps.pop().note}; {note}"
        c.result(name, False, note)
    finally:
        with contextlib.suppress(CheckAbort):
            motors.stop_motors(c)
        rig.command = HANDS_OFF
    vehicle = replace(
        VehicleCheck(),
        name=name,
        date=datetime.now(UTC).isoformat(timespec="seconds"),
        baud=baud,
        axes=c.axes,
        gesture=c.gesture,
        **c.found,  # type: ignore[arg-type]  # each validated by VehicleCheck
    )
    return CheckFile(vehicle, c.steps)
