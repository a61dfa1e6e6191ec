"""The props-off check's steps that turn the motors, props off: which stick gesture starts
and stops them and how late LL_STATUS shows it, the yaw that is safe at zero thrust, the
stick signs and scale of the LLP's controller, what the LLP does when commands stop; and
the last, props on: the thrust of the pilot's R/C hover, the bridge only listening.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable

from asctec import units
from asctec.gesture import Gesture, gesture_yaw
from asctec.packets import (
    CTRL_ALL,
    CTRL_THRUST,
    CTRL_YAW,
    ControllerOutput,
    CtrlInput,
    ImuCalcData,
    RcData,
)
from bridge.llp_mode import ACC, MODE_MASK, SERIAL_ACTIVE, SERIAL_ENABLED
from bridge.motor_switch import HOLD_MAX
from bridge.props_off_person import Action
from bridge.props_off_rig import HANDS_OFF, NEUTRAL, CheckAbort
from bridge.props_off_steps import CheckRun

__all__ = [
    "command_stop",
    "controller",
    "gesture",
    "hover",
    "stop_motors",
    "zero_thrust_yaw",
]

TIMEOUT_LIMIT = 1.0
"""Longest acceptable time [s] the LLP flies the last command after commands stop."""
PROPS_OFF_THRUST = 800
"""Thrust counts commanded with the props off, to see the LLP take a command."""
GESTURE_WAIT = HOLD_MAX + 1.0
"""Seconds a gesture is held before it counts as doing nothing."""
SCALE_STEPS = 8
"""Halvings of the interval (1/4 to 4 times the hand tilt) that find the levelling
command: to within 0.6 % of it."""
STICK_SCALE = (0.7, 2.0)
"""The tilt per stick count (against the bridge's 25 mdeg) the bridge flies: below, a full
stick no longer reaches the tilt limit; above, a count is too coarse."""


def _hold(
    c: CheckRun, yaw: int, until: Callable[[], bool], keep: float = 0.0
) -> tuple[float | None, bool]:
    """Hold the gesture stick `yaw` until `until()` (at most `GESTURE_WAIT`), then `keep`
    seconds longer watching whether it undoes itself; neutral after. Returns (seconds until
    `until()` or None, whether it undid itself)."""
    c.rig.command = CtrlInput.make(0, 0, yaw, 0, CTRL_YAW | CTRL_THRUST)
    took = c.rig.until(GESTURE_WAIT, until)
    undone = took is not None and keep > 0 and c.rig.until(keep, lambda: not until()) is not None
    c.rig.command = NEUTRAL
    c.rig.wait(0.5)
    return took, undone


GESTURE_SIGNS: dict[tuple[int, int], Gesture] = {
    (-1, 1): "sdk",
    (-1, -1): "toggle-negative",
    (1, 1): "toggle-positive",
}
"""(start stick sign, stop stick sign) of each convention."""


def gesture(c: CheckRun) -> None:
    """Which stick gesture starts and stops the motors, how long `motors_on` and `flying`
    take to show it, and whether a gesture held on toggles again."""
    rig = c.rig
    c.person.do(Action.STAND_CLEAR)
    if rig.motors():
        raise CheckAbort("the motors already turn: stop them with the R/C first")
    start_sign, started, toggles = 0, None, False
    for sign in (-1, 1):  # held on 2 s after the start: does it toggle again?
        started, toggles = _hold(c, sign * units.STICK_MAX, rig.motors, keep=2.0)
        if started is not None:
            start_sign = sign
            break
    if started is None:
        raise CheckAbort("neither yaw stick at minimum thrust started the motors")
    flying = rig.until(1.0, lambda: bool(rig.status().flying))
    if not rig.motors():  # it toggled off again
        _hold(c, start_sign * units.STICK_MAX, rig.motors)
    stop_sign, stop_time = 0, None
    for sign in (-start_sign, start_sign):
        stop_time = _hold(c, sign * units.STICK_MAX, lambda: not rig.motors())[0]
        if stop_time is not None:
            stop_sign = sign
            break
    if stop_time is None:
        raise CheckAbort("the motors turn and no stick gesture stops them: stop them by R/C")
    found = GESTURE_SIGNS.get((start_sign, stop_sign))
    if found is None:
        raise CheckAbort("yaw +2047 starts and -2047 stops: a convention the bridge lacks")
    c.found.update(
        start_time=round(started, 2),
        stop_time=round(stop_time, 2),
        status_lag=round(max(started, stop_time) + 0.5, 2),
        held_gesture_toggles=toggles,
    )
    note = (
        f"{found}: motors_on {started:.2f} s after the gesture began, off {stop_time:.2f} s; "
        f"flying {'stays 0 (props off)' if flying is None else f'after {flying:.2f} s'}; "
        f"a held gesture {'toggles again' if toggles else 'does not toggle again'}"
    )
    if found != c.gesture:
        note += f"; detected {found}, not {c.gesture} as given"
    if toggles:  # the bridge holds a gesture until the (lagging) status shows it worked
        note += ": the bridge's gesture could toggle twice"
    c.gesture = found
    c.result("gesture", not toggles, note)


def _start_motors(c: CheckRun) -> None:
    """Motors on with the gesture found (for the steps that need them)."""
    if not c.rig.motors() and _hold(c, gesture_yaw(c.gesture, True), c.rig.motors)[0] is None:
        raise CheckAbort("the motors did not start again")


def stop_motors(c: CheckRun) -> None:
    """Motors off with the gesture found, unless the props are on (the pilot's)."""
    if not c.props_on and c.rig.motors():
        _hold(c, gesture_yaw(c.gesture, False), lambda: not c.rig.motors())


def zero_thrust_yaw(c: CheckRun) -> None:
    """Thrust 0 with yaw at 1700, 1800, 1900: the largest that keeps the motors running."""
    rig = c.rig
    _start_motors(c)
    safe = 0
    for yaw in (1700, 1800, 1900):
        stopped = False
        for sign in (1, -1):
            rig.command = CtrlInput.make(0, 0, sign * yaw, 0, CTRL_YAW | CTRL_THRUST)
            stopped = rig.until(2.0, lambda: not rig.motors()) is not None
            rig.command = NEUTRAL
            rig.wait(0.3)
            if stopped:
                break
        if stopped:
            _start_motors(c)
            break
        safe = yaw
    c.found["zero_thrust_yaw"] = safe or 1000
    ok = safe >= 1700
    note = f"the motors kept running at thrust 0 up to yaw ±{safe}" if safe else ""
    c.result("zero-thrust yaw", ok, note or "yaw ±1700 at thrust 0 stopped the motors")


def _output(c: CheckRun, index: int) -> float:
    """CONTROLLER_OUTPUT's roll (0), pitch (1) or yaw (2), settled."""
    c.rig.wait(0.5)
    out = c.rig.latest(ControllerOutput)
    if out is None:
        raise CheckAbort("no CONTROLLER_OUTPUT from the LLP")
    return float((out.roll, out.nick, out.yaw)[index])


def _tilt_command(c: CheckRun, index: int, tilt: float) -> CtrlInput:
    """A CTRL_INPUT asking for `tilt` [rad] of roll (`index` 0) or pitch (1), as the bridge
    makes it (25 mdeg a count)."""
    roll, pitch = (tilt, 0.0) if index == 0 else (0.0, tilt)
    return CtrlInput.make(*units.sticks_from_tilt(roll, pitch, c.axes), 0, 0, CTRL_ALL)


def _level_under_hand(c: CheckRun, index: int, hand: float, base: float) -> float | None:
    """The tilt the bridge must ask for [rad, as it thinks of it] to level CONTROLLER_OUTPUT
    while the frame is held at `hand` [rad]: where the firmware's commanded tilt meets the
    one it sees (found by halving the interval); None if no command in 1/4 to 4 times the
    hand tilt levels it (a stick scale far off, or the stick's sign)."""
    lo, hi = hand / 4.0, hand * 4.0  # same sign as the hand: the output falls through base
    c.rig.command = _tilt_command(c, index, lo)
    below = _output(c, index) - base
    c.rig.command = _tilt_command(c, index, hi)
    if (_output(c, index) - base) * below >= 0:
        return None
    for _ in range(SCALE_STEPS):
        mid = math.sqrt(lo * hi) if lo > 0 else -math.sqrt(lo * hi)
        c.rig.command = _tilt_command(c, index, mid)
        if (_output(c, index) - base) * below > 0:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi) if lo > 0 else -math.sqrt(lo * hi)


def controller(c: CheckRun) -> None:
    """The LLP's controller against the sticks (what the IMU's signs cannot show): a
    command moves CONTROLLER_OUTPUT the way a hand tilt the other way does (the stick
    signs); the command that levels the output under the hand tilt gives the tilt per stick
    count against the bridge's 25 mdeg (the firmware's K_stick), kept as `stick_scale`; the
    serial yaw stick moves the output the way the pilot's R/C yaw stick does (its sign)."""
    rig = c.rig
    _start_motors(c)
    problems, scales = [], []
    for index, (name, hand) in enumerate((("roll", Action.LEFT_DOWN), ("pitch", Action.NOSE_DOWN))):
        c.person.do(Action.LEVEL)
        rig.command = CtrlInput.make(0, 0, 0, 0, CTRL_ALL)
        base = _output(c, index)
        tilt = math.radians(5.0)
        rig.command = _tilt_command(c, index, tilt if index == 0 else -tilt)  # right down, nose up
        commanded = _output(c, index) - base
        rig.command = CtrlInput.make(0, 0, 0, 0, CTRL_ALL)
        c.person.do(hand)  # tilted the other way by hand: the loop pushes the same way
        by_hand = _output(c, index) - base
        held = math.radians(c.attitude()[index])
        if commanded == 0 or by_hand == 0 or (commanded > 0) != (by_hand > 0):
            problems.append(f"{name}: command {commanded:+.0f}, hand tilt {by_hand:+.0f}")
        else:
            asked = _level_under_hand(c, index, held, base)
            if asked is None:
                problems.append(
                    f"{name}: no command levels the output at {math.degrees(held):+.0f} deg"
                )
            else:
                scales.append(held / asked)
        c.person.do(Action.LEVEL)
    yaw = _yaw_sign(c)
    if yaw:
        problems.append(yaw)
    rig.command = NEUTRAL
    note = "; ".join(problems)
    if scales:
        scale = statistics.fmean(scales)
        c.found["stick_scale"] = round(scale, 3)
        said = f"tilt per stick count {scale:.2f} times the bridge's 25 mdeg"
        if not STICK_SCALE[0] <= scale <= STICK_SCALE[1]:
            problems.append(f"{said}: outside {STICK_SCALE[0]}-{STICK_SCALE[1]}, not flown")
        note = "; ".join(problems) or f"the stick signs and the yaw stick's agree; {said}"
    c.result("controller", not problems, note)


def _yaw_sign(c: CheckRun) -> str:
    """The serial yaw stick against the pilot's (right: clockwise) on CONTROLLER_OUTPUT's
    yaw: "" if they agree, else what was seen."""
    rig = c.rig
    not_yaw = CTRL_ALL & ~CTRL_YAW  # the R/C keeps the yaw
    rig.command = CtrlInput.make(0, 0, 0, 0, not_yaw)
    base = _output(c, 2)
    c.person.do(Action.RC_YAW_RIGHT)
    by_rc = _output(c, 2) - base
    c.person.do(Action.RC_YAW_CENTRE)
    clockwise = units.yaw_rate_to_stick(-math.radians(30.0), c.axes)  # as the bridge does
    rig.command = CtrlInput.make(0, 0, clockwise, 0, CTRL_ALL)
    by_serial = _output(c, 2) - base
    rig.command = CtrlInput.make(0, 0, 0, 0, CTRL_ALL)
    if by_rc == 0 or by_serial == 0 or (by_rc > 0) != (by_serial > 0):
        return f"yaw: R/C right {by_rc:+.0f}, the bridge's clockwise {by_serial:+.0f}"
    return ""


def command_stop(c: CheckRun) -> None:
    """What the LLP does when commands stop (the process stalls), and when the TX wire is
    pulled (the person watches)."""
    rig = c.rig
    _start_motors(c)
    rig.command = CtrlInput.make(0, 0, 0, PROPS_OFF_THRUST, CTRL_ALL)
    active = rig.until(1.0, lambda: bool(rig.status().flight_mode & SERIAL_ACTIVE))
    if active is None:
        rig.command = NEUTRAL
        c.result("command stop", False, "the serial-active bit never set: cannot tell")
        return
    rig.wait(0.5)
    rig.command = None  # the process stalls: nothing written, polls go on
    stopped_at = rig.last_command
    back = rig.until(3.0, lambda: not rig.status().flight_mode & SERIAL_ACTIVE)
    timeout = None if back is None else round(rig.clock() - stopped_at, 2)
    rig.command = CtrlInput.make(0, 0, 0, PROPS_OFF_THRUST, CTRL_ALL)
    rig.wait(0.5)
    c.person.do(Action.PULL_TX)
    rig.silent = True  # what the person does to the wire, the emulated rig does to itself
    rig.wait(3.0)
    rig.silent = False
    idle = c.person.ask("With the TX wire out, did the motors go back to idle within 1 s?")
    rig.command = NEUTRAL
    rig.wait(0.5)
    c.found["command_timeout"] = timeout
    if timeout is None:
        seen = "commands stopped: the LLP flies the last one for ever (3 s seen)"
    else:
        seen = f"commands stopped: the R/C has it after {timeout:.2f} s"
    wire = {True: "idle", False: "NOT idle", None: "not answered"}[idle]
    ok = timeout is not None and timeout <= TIMEOUT_LIMIT and idle is True
    c.result("command stop", ok, f"{seen}; TX wire pulled: {wire}")


def hover(c: CheckRun) -> None:
    """Props on: the thrust of an R/C hover, from RC_DATA while the pilot hovers with the
    serial switch off and the bridge only listens."""
    rig = c.rig
    stop_motors(c)
    if rig.until(3.0, lambda: not rig.motors()) is None:
        raise CheckAbort("the motors still turn: stop them before the propellers go on")
    c.props_on = True
    rig.command = HANDS_OFF
    c.person.do(Action.PILOT_HOVER)
    samples: list[float] = []
    still_since: float | None = None
    switched_on = False

    def steady() -> bool:
        nonlocal still_since, switched_on
        imu, rc, status = rig.latest(ImuCalcData), rig.latest(RcData), rig.status()
        if status.flight_mode & SERIAL_ENABLED or status.flight_mode & MODE_MASK != ACC:
            switched_on = switched_on or bool(status.flight_mode & SERIAL_ENABLED)
            still_since, samples[:] = None, []  # only the pilot's own acc-mode hover counts
            return False
        if imu is None or rc is None or not rig.motors():
            return False
        if abs(imu.dheight) > 100 or imu.height < 500:
            still_since, samples[:] = None, []
            return False
        still_since = still_since if still_since is not None else rig.clock()
        samples.append(float(rc.out2))
        return rig.clock() - still_since >= 5.0

    took = rig.until(30.0, steady, step=0.1)
    c.person.do(Action.PILOT_LAND)
    rig.until(60.0, lambda: not rig.motors(), step=0.2)
    if took is None or not samples:
        why = "the serial switch was on" if switched_on else "no steady hover"
        c.result("hover", False, f"{why} (5 s within 10 cm/s, above 0.5 m, acc mode, switch off)")
        return
    counts = round(statistics.fmean(samples))
    c.found["hover_thrust"] = float(counts)
    c.result("hover", True, f"the R/C hover takes {counts} thrust counts")
