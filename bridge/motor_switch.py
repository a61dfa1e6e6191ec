"""Starting and stopping the real motors with the stick gesture, and watching what the
LLP's flags do late or twice.

A start or a stop is the gesture of `asctec.gesture` (thrust at minimum, yaw at full
deflection) held until LL_STATUS shows the motors changed, at most `HOLD_MAX` seconds, then
neutral sticks. The LLP reports the motors only in LL_STATUS, polled at a few hertz, and its
flags may lag the motors (the props-off check measures by how much: `status_lag`). So:
- a gesture that shows nothing within `HOLD_MAX` is judged on a status that arrived
  `status_lag` after it ended; a start still not shown then is given up and reported, and
  if the motors start anyway within `LATE_WATCH` seconds, they are stopped (the operator
  was told they did not start);
- a stop (a kill) keeps the thrust at zero and is repeated while the motors still turn,
  but only on a status that arrived more than `status_lag` after the last gesture ended:
  with a toggling gesture, a repeat on a stale status would start them again.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from asctec.gesture import Gesture, gesture_yaw
from asctec.packets import CTRL_THRUST, CTRL_YAW, CtrlInput

__all__ = ["HOLD_MAX", "LATE_WATCH", "STATUS_LAG", "MotorSwitch"]

log = logging.getLogger("hummingbird.bridge")

HOLD_MAX = 1.5
"""Longest a gesture is held [s] (the sources hold it 0.2-1.5 s)."""
NEUTRAL_AFTER = 0.2
"""Neutral sticks after a gesture [s], so that the LLP sees the stick come back."""
LATE_WATCH = 5.0
"""Seconds after a start given up during which motors that start anyway are stopped."""
STATUS_LAG = 1.0
"""How late LL_STATUS may show the motors [s] when no props-off check measured it."""
RETRY_AFTER = 2.0
"""Shortest time between two stop gestures [s]."""
JUDGE_MAX = 3.0
"""Seconds past `status_lag` a gesture's outcome is awaited without any fresh status."""
ZERO_THRUST = CtrlInput.make(0, 0, 0, 0, CTRL_YAW | CTRL_THRUST)


class MotorSwitch:
    """The gesture under way, if any, and the stop that must be seen through."""

    def __init__(
        self, gesture: Gesture, clock: Callable[[], float], status_lag: float = STATUS_LAG
    ) -> None:
        self.gesture = gesture
        self.clock = clock
        self.status_lag = status_lag
        self.want: bool | None = None
        """A gesture held now: start (True) or stop (False)."""
        self.stopping = False
        """Stop asked for and the motors not yet seen stopped: thrust zero."""
        self.problem: str | None = None
        """The last thing that went wrong (the backend reports it)."""
        self._failed_start: str | None = None
        self._since = -math.inf
        self._ended = -math.inf
        self._judging: bool | None = None  # a gesture held out, awaiting a late status
        self._neutral_until = -math.inf
        self._late_until = -math.inf

    def start(self) -> None:
        """Begin the start gesture."""
        self.stopping, self._late_until, self._judging = False, -math.inf, None
        self._begin(True)

    def stop(self) -> None:
        """Stop the motors (once: a second call changes nothing)."""
        if self.stopping:
            return
        starting = self.want is True or self._judging is True
        self.stopping, self._judging = True, None
        if starting:  # they may have started: watch, and stop them if they show
            self._late_until = self.clock() + LATE_WATCH
            if self.gesture != "sdk":
                self.want = None
                self._ended = self.clock()
                return
        self._begin(False)

    def abandon(self, why: str) -> None:
        """Drop what is under way: the LLP cannot be reached or the R/C has the vehicle. A
        stop not carried out is said so, never sent later."""
        if self.stopping:
            self.problem = f"kill not carried out: {why}; the R/C has the vehicle"
            log.warning("%s", self.problem)
        self.want = self._judging = None
        self.stopping = False
        self._late_until = -math.inf

    @property
    def busy(self) -> bool:
        """A gesture is held, or its outcome awaited (LL_STATUS matters more now)."""
        return self.want is not None or self._judging is not None

    def take_failed_start(self) -> str | None:
        """Why the last start came to nothing (once), or None."""
        why, self._failed_start = self._failed_start, None
        return why

    def _begin(self, on: bool) -> None:
        self.want = on
        self._since = self.clock()
        log.info("motors %s: stick gesture", "start" if on else "stop")

    def _give_up(self, start: bool, now: float, why: str) -> None:
        """A gesture that did nothing, or whose outcome cannot be seen."""
        self._judging = None
        self.problem = f"the motors did not {'start' if start else 'stop'}: {why}"
        log.warning("%s", self.problem)
        if start:
            self._failed_start = self.problem
            self._late_until = now + LATE_WATCH

    def _end(self, now: float) -> None:
        self.want = None
        self._ended = now
        self._neutral_until = now + NEUTRAL_AFTER

    def _shown(self, motors: bool | None, on: bool, status_time: float) -> bool:
        """The status shows the gesture's outcome: motors on after a start (they were off),
        off on a status `status_lag` newer than the gesture's beginning."""
        return motors is on and (on or status_time > self._since + self.status_lag)

    def _still_judging(self, motors: bool | None, status_time: float, now: float) -> bool:
        """A held-out gesture's outcome: seen, given up, or still awaited (True)."""
        assert self._judging is not None  # only called while judging
        fresh = status_time > self._ended + self.status_lag
        if self._shown(motors, self._judging, status_time):
            self._judging = None  # it worked, late
        elif fresh and motors is not None:
            self._give_up(self._judging, now, f"not shown {self.status_lag:g} s after")
        elif now - self._ended > self.status_lag + JUDGE_MAX:
            self._give_up(self._judging, now, "no LL_STATUS to tell")
        else:
            return True
        return False

    def command(self, motors: bool | None, status_time: float) -> CtrlInput | None:
        """This cycle's command while the switch has one (the gesture, neutral after it, or
        zero thrust until a stop shows), else None. `motors`: LL_STATUS says they turn
        (None: no fresh LL_STATUS); `status_time`: when the newest LL_STATUS arrived."""
        now = self.clock()
        if self.want is not None:
            if self._shown(motors, self.want, status_time):
                self._end(now)
            elif now - self._since > HOLD_MAX:
                self._judging = self.want  # held long enough: wait for a late status
                self._end(now)
            else:
                yaw = gesture_yaw(self.gesture, self.want)
                return CtrlInput.make(0, 0, yaw, 0, CTRL_YAW | CTRL_THRUST)
        if self._judging is not None and self._still_judging(motors, status_time, now):
            return ZERO_THRUST
        if motors is True and now < self._late_until:
            self._late_until = -math.inf
            self.problem = "the motors started late, after the start was given up: stopping them"
            log.warning("%s", self.problem)
            self.stopping = True
            self._begin(False)
            return self.command(motors, status_time)
        if self.stopping:
            if self._shown(motors, False, status_time):
                self.stopping = False
            elif (
                motors is True
                and status_time > self._ended + self.status_lag
                and now - self._since > RETRY_AFTER
            ):
                self._begin(False)  # a fresh status says they still turn: once more
                return self.command(motors, status_time)
        if now < self._neutral_until or self.stopping:
            return ZERO_THRUST
        return None
