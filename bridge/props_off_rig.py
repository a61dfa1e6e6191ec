"""The props-off check's side of the serial line (`PropsOffRig`): each cycle one poll and
the command the step under way holds, on a thread at a real port or stepped by a modelled
line in tests; and `CheckAbort`, which ends the check early.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import TypeVar

from asctec.packets import (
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
from bridge.llp_link import LlpLink

__all__ = ["HANDS_OFF", "NEUTRAL", "RATE", "CheckAbort", "PropsOffRig"]

P = TypeVar("P", bound=Packet)

RATE = 20.0
"""Serial cycles per second during the check: every cycle polls LL_STATUS too, to time it."""
HANDS_OFF = CtrlInput.make(0, 0, 0, 0, 0)
NEUTRAL = CtrlInput.make(0, 0, 0, 0, CTRL_YAW | CTRL_THRUST)
"""Sticks centred, thrust zero, the serial interface in command of yaw and thrust."""


class CheckAbort(Exception):
    """The check cannot go on (no link, the person quit); the message says why."""


class PropsOffRig:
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

        thread = threading.Thread(target=cycle, name="props-off check", daemon=True)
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
            raise CheckAbort("no LL_STATUS from the LLP")
        return s

    def motors(self) -> bool:
        """LL_STATUS says the motors turn."""
        return bool(self.status().motors_on)
