"""The props-off bench check of a real Hummingbird: what only the vehicle can tell, asked of
it step by step with a person at the frame, written to a check file the bridge loads.

`run_bench_check(rig, person, ...)` runs the steps in order; each prompts the `person` for
what hands must do (tilt the frame, flip a switch) and measures what the LLP reports:
- link: frames, the acknowledge byte;
- switch: flightMode with the serial switch on (acc mode), off, and in GPS mode;
- axes: the signs of roll, pitch and yaw against hand tilts, which give the firmware's axis
  convention (or none: a firmware that matches neither is refused);
- heading: the compass at four headings;
- gesture: which stick gesture starts and stops the motors, how long `motors_on` and
  `flying` take to show it, and whether a gesture held on toggles again;
- zero-thrust yaw: thrust 0 with yaw at 1700, 1800, 1900 keeps the motors running?
- controller: a 5-degree command moves CONTROLLER_OUTPUT the way a hand tilt the other way
  does (the stick signs, which the IMU signs cannot show);
- command stop: what the LLP does when commands stop (the process stalls), and when the
  TX wire is pulled (the person watches);
- hover (props on, optional): the thrust of an R/C hover, from RC_DATA while the pilot
  hovers and the bridge only listens.
The `rig` is the serial side: a poll and the current command each cycle (`BenchRig`), run by
a thread on a real port or stepped by a modelled line in tests. A person is a terminal
(`TerminalPerson`), nobody (`AbsentPerson`, for `--yes`: steps that need hands fail), or a
script in tests.
"""

from __future__ import annotations

import contextlib
import math
import statistics
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from enum import Enum
from typing import Protocol, TypeVar, cast

from asctec import units
from asctec.gesture import Gesture, gesture_yaw
from asctec.packets import (
    CTRL_ALL,
    CTRL_THRUST,
    CTRL_YAW,
    ControllerOutput,
    CtrlInput,
    ImuCalcData,
    LLStatus,
    Packet,
    RcData,
)
from asctec.protocol import encode_ctrl_input, encode_poll
from bridge.check_file import CheckFile, StepResult, VehicleCheck
from bridge.llp_link import LlpLink
from bridge.llp_mode import (
    ACC,
    MODE_MASK,
    SERIAL_ACTIVE,
    SERIAL_ENABLED,
    describe,
    mode_problem,
)
from bridge.motor_switch import HOLD_MAX

__all__ = [
    "AbsentPerson",
    "Action",
    "BenchAbort",
    "BenchRig",
    "Person",
    "TerminalPerson",
    "run_bench_check",
]

P = TypeVar("P", bound=Packet)

RATE = 20.0
"""Serial cycles per second during the check: every cycle polls LL_STATUS too, to time it."""
TILT_SEEN = 10.0
"""Degrees a hand tilt (asked for about 20) must show."""
HEADING_TOLERANCE = 10.0
"""Degrees of compass error the check accepts."""
TIMEOUT_LIMIT = 1.0
"""Longest acceptable time [s] the LLP flies the last command after commands stop."""
BENCH_THRUST = 800
"""Thrust counts commanded with the props off, to see the LLP take a command."""
HANDS_OFF = CtrlInput.make(0, 0, 0, 0, 0)
NEUTRAL = CtrlInput.make(0, 0, 0, 0, CTRL_YAW | CTRL_THRUST)
"""Sticks centred, thrust zero, the serial interface in command of yaw and thrust."""


class BenchAbort(Exception):
    """The check cannot go on (no link, the person quit); the message says why."""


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


HEADINGS = {Action.NORTH: 0.0, Action.EAST: 90.0, Action.SOUTH: 180.0, Action.WEST: 270.0}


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
            raise BenchAbort("stopped by the person at the frame")

    def ask(self, question: str) -> bool | None:
        """Ask until the answer is y or n."""
        while True:
            answer = self._read(f"?? {question} [y/n] ")
            if answer in ("y", "n"):
                return answer == "y"
            if answer == "q":
                raise BenchAbort("stopped by the person at the frame")

    def say(self, text: str) -> None:
        """Print."""
        print(f"   {text}", flush=True)

    @staticmethod
    def _read(prompt: str) -> str:
        try:
            return input(prompt).strip().lower()
        except EOFError:
            raise BenchAbort("no one at the terminal (end of input): use --yes") from None
        except KeyboardInterrupt:
            raise BenchAbort("stopped with Ctrl-C") from None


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


class BenchRig:
    """The check's side of the serial line: each cycle one poll and the current command
    (`command`; None: nothing is written, as when the process stalls). Cycled by
    `run_thread` on a real port, or by whoever calls `poll()` and `control()` (a modelled
    line); `wait(seconds)` lets time pass either way."""

    def __init__(
        self,
        link: LlpLink,
        wait: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.wait = wait
        self.clock = clock
        self.command: CtrlInput | None = HANDS_OFF
        self.silent = False  # nothing at all is written (the TX wire is pulled)
        self.cycles = 0
        self.last_command = -math.inf  # when the last CTRL_INPUT went out
        self._stop = threading.Event()

    def poll(self) -> None:
        """Ask for the attitude, the status and the controller output (RC_DATA at 4 Hz)."""
        if self.silent:
            return
        mask = ImuCalcData.REQUEST | LLStatus.REQUEST | ControllerOutput.REQUEST
        if self.cycles % 5 == 0:
            mask |= RcData.REQUEST
        self.link.write(encode_poll(mask), "p")
        self.cycles += 1

    def control(self) -> None:
        """Send the current command, if any."""
        self.link.check_health()
        if self.command is not None and not self.silent:
            self.link.write(encode_ctrl_input(self.command), "di")
            self.last_command = self.clock()

    def run_thread(self, rate: float = RATE) -> threading.Thread:
        """Cycle in a thread at `rate` until `stop()` (a real port)."""

        def cycle() -> None:
            period = 1.0 / rate
            while not self._stop.wait(period / 2):
                self.poll()
                self._stop.wait(period / 2)
                self.control()

        thread = threading.Thread(target=cycle, name="bench check", daemon=True)
        thread.start()
        return thread

    def stop(self) -> None:
        """Stop the thread; hands off."""
        self.command = HANDS_OFF
        self.control()
        self._stop.set()

    def latest(self, cls: type[P]) -> P | None:
        """The newest packet of a kind."""
        got = self.link.latest(cls)
        return got[1] if got is not None else None

    def until(self, seconds: float, cond: Callable[[], bool], step: float = 0.05) -> float | None:
        """Seconds until `cond()` holds, within `seconds` (None: it did not)."""
        start = self.clock()
        while True:
            if cond():
                return self.clock() - start
            if self.clock() - start >= seconds:
                return None
            self.wait(step)

    def status(self) -> LLStatus:
        """The newest LL_STATUS (the link step made sure there is one)."""
        s = self.latest(LLStatus)
        if s is None:
            raise BenchAbort("no LL_STATUS from the LLP")
        return s

    def motors(self) -> bool:
        """LL_STATUS says the motors turn."""
        return bool(self.status().motors_on)


@dataclass
class _Check:
    """What the steps found so far."""

    rig: BenchRig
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
            raise BenchAbort("no IMU_CALCDATA from the LLP")
        r, q, y = units.attitude_from_llp(p.angle_nick, p.angle_roll, p.angle_yaw, self.axes)
        return math.degrees(r), math.degrees(q), math.degrees(y)

    def raw_angles(self, settle: float = 0.5) -> tuple[float, float, float]:
        """(nick, roll, yaw) [deg] as the LLP reports them."""
        self.rig.wait(settle)
        p = self.rig.latest(ImuCalcData)
        if p is None:
            raise BenchAbort("no IMU_CALCDATA from the LLP")
        return p.angle_nick / units.ANGLE, p.angle_roll / units.ANGLE, p.angle_yaw / units.ANGLE


def _link(c: _Check) -> None:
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
        raise BenchAbort(
            "no telemetry from the LLP within 3 s (baud? port?)"
            if frames == 0
            else "telemetry, but no IMU_CALCDATA, LL_STATUS and acknowledge"
        )
    c.found["ack_code"] = rig.link.ack_code
    c.result("link", True, f"frames, acknowledge byte {rig.link.ack_code:#04x}")


def _flight_mode(c: _Check, action: Action) -> int:
    """flightMode once the person has done `action` (a switch) and it has settled."""
    c.person.do(action)
    c.rig.wait(1.0)
    return c.rig.status().flight_mode


def _switch(c: _Check) -> None:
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
        raise BenchAbort("the LLP is not in acc mode with the serial switch on: cannot go on")


def _axes(c: _Check) -> None:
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


def _heading(c: _Check) -> None:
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


GESTURE_WAIT = HOLD_MAX + 1.0
"""Seconds a gesture is held before it counts as doing nothing."""


def _hold(
    c: _Check, yaw: int, until: Callable[[], bool], keep: float = 0.0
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


def _gesture(c: _Check) -> None:
    rig = c.rig
    c.person.do(Action.STAND_CLEAR)
    if rig.motors():
        raise BenchAbort("the motors already turn: stop them with the R/C first")
    start_sign, started, toggles = 0, None, False
    for sign in (-1, 1):  # held on 2 s after the start: does it toggle again?
        started, toggles = _hold(c, sign * units.STICK_MAX, rig.motors, keep=2.0)
        if started is not None:
            start_sign = sign
            break
    if started is None:
        raise BenchAbort("neither yaw stick at minimum thrust started the motors")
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
        raise BenchAbort("the motors turn and no stick gesture stops them: stop them by R/C")
    gesture = GESTURE_SIGNS.get((start_sign, stop_sign))
    if gesture is None:
        raise BenchAbort("yaw +2047 starts and -2047 stops: a convention the bridge lacks")
    c.found.update(
        start_time=round(started, 2),
        stop_time=round(stop_time, 2),
        status_lag=round(max(started, stop_time) + 0.5, 2),
        held_gesture_toggles=toggles,
    )
    note = (
        f"{gesture}: motors_on {started:.2f} s after the gesture began, off {stop_time:.2f} s; "
        f"flying {'stays 0 (props off)' if flying is None else f'after {flying:.2f} s'}; "
        f"a held gesture {'toggles again' if toggles else 'does not toggle again'}"
    )
    if gesture != c.gesture:
        note += f"; detected {gesture}, not {c.gesture} as given"
    if toggles:  # the bridge holds a gesture until the (lagging) status shows it worked
        note += ": the bridge's gesture could toggle twice"
    c.gesture = gesture
    c.result("gesture", not toggles, note)


def _start(c: _Check) -> None:
    """Motors on with the gesture found (for the steps that need them)."""
    if not c.rig.motors() and _hold(c, gesture_yaw(c.gesture, True), c.rig.motors)[0] is None:
        raise BenchAbort("the motors did not start again")


def _stop(c: _Check) -> None:
    if not c.props_on and c.rig.motors():
        _hold(c, gesture_yaw(c.gesture, False), lambda: not c.rig.motors())


def _zero_thrust_yaw(c: _Check) -> None:
    rig = c.rig
    _start(c)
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
            _start(c)
            break
        safe = yaw
    c.found["zero_thrust_yaw"] = safe or 1000
    ok = safe >= 1700
    note = f"the motors kept running at thrust 0 up to yaw ±{safe}" if safe else ""
    c.result("zero-thrust yaw", ok, note or "yaw ±1700 at thrust 0 stopped the motors")


def _output(c: _Check, index: int) -> float:
    c.rig.wait(0.5)
    out = c.rig.latest(ControllerOutput)
    if out is None:
        raise BenchAbort("no CONTROLLER_OUTPUT from the LLP")
    return float((out.roll, out.nick)[index])


def _controller(c: _Check) -> None:
    rig = c.rig
    _start(c)
    problems = []
    for index, (name, hand) in enumerate((("roll", Action.LEFT_DOWN), ("pitch", Action.NOSE_DOWN))):
        c.person.do(Action.LEVEL)
        rig.command = CtrlInput.make(0, 0, 0, 0, CTRL_ALL)
        base = _output(c, index)
        tilt = math.radians(5.0)
        roll, pitch = (tilt, 0.0) if index == 0 else (0.0, -tilt)  # right down, nose up
        rig.command = CtrlInput.make(*units.sticks_from_tilt(roll, pitch, c.axes), 0, 0, CTRL_ALL)
        commanded = _output(c, index) - base
        rig.command = CtrlInput.make(0, 0, 0, 0, CTRL_ALL)
        c.person.do(hand)  # tilted the other way by hand: the loop pushes the same way
        by_hand = _output(c, index) - base
        c.person.do(Action.LEVEL)
        if commanded == 0 or by_hand == 0 or (commanded > 0) != (by_hand > 0):
            problems.append(f"{name}: command {commanded:+.0f}, hand tilt {by_hand:+.0f}")
    rig.command = NEUTRAL
    c.result(
        "controller",
        not problems,
        "; ".join(problems) or "a command moves CONTROLLER_OUTPUT as the hand tilt does",
    )


def _command_stop(c: _Check) -> None:
    rig = c.rig
    _start(c)
    rig.command = CtrlInput.make(0, 0, 0, BENCH_THRUST, CTRL_ALL)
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
    rig.command = CtrlInput.make(0, 0, 0, BENCH_THRUST, CTRL_ALL)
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


def _hover(c: _Check) -> None:
    rig = c.rig
    _stop(c)
    if rig.until(3.0, lambda: not rig.motors()) is None:
        raise BenchAbort("the motors still turn: stop them before the propellers go on")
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
    hover = round(statistics.fmean(samples))
    c.found["hover_thrust"] = float(hover)
    c.result("hover", True, f"the R/C hover takes {hover} thrust counts")


STEPS = (_link, _switch, _axes, _heading, _gesture, _zero_thrust_yaw, _controller, _command_stop)


def run_bench_check(
    rig: BenchRig,
    person: Person,
    *,
    name: str,
    baud: int,
    axes: units.Axes = "ned",
    gesture: Gesture = "sdk",
    hover: bool = True,
) -> CheckFile:
    """Every step in order (the hover last, props on, if `hover`). A step that makes going on
    pointless (`BenchAbort`: no link, no start, the person quit) ends the check as a failed
    step; the motors are stopped at the end whatever happened."""
    c = _Check(rig, person, axes, gesture)
    try:
        for step in (*STEPS, _hover) if hover else STEPS:
            step(c)
    except KeyboardInterrupt:
        c.result(step.__name__.strip("_").replace("_", " "), False, "check stopped: Ctrl-C")
    except BenchAbort as exc:
        name = step.__name__.strip("_").replace("_", " ")
        note = f"check stopped: {exc}"
        if c.steps and c.steps[-1].name == name:  # the step gave its verdict, then stopped
            note = f"{c.steps.pop().note}; {note}"
        c.result(name, False, note)
    finally:
        with contextlib.suppress(BenchAbort):
            _stop(c)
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
