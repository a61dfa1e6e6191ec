"""Who flies the real vehicle, the R/C pilot or the bridge: one state (`Owner`), changed only
by `Ownership.update`, which takes an `Event` the state allows (`TRANSITIONS`) and refuses,
and logs, one it does not.

The bridge commands only motors it started with the stick gesture (STARTING, then BRIDGE)
or took over with a forced arm (TAKING_OVER, ramping from the pilot's throttle, then
BRIDGE); motors the R/C started are the pilot's (PILOT). It lets go to the R/C when the
endpoint disarms or releases, when its cycle finds a reason (LET_GO), or at once from any
thread (HANDS_OFF: LETTING_GO until its cycle hands the vehicle over). When the bridge
lets go or refuses an arm, the endpoint hears why, once (`take_reason`); flying again takes
a new arm.
"""

from __future__ import annotations

import logging
import threading
from enum import Enum

__all__ = ["TRANSITIONS", "Event", "Owner", "Ownership"]

log = logging.getLogger("hummingbird.bridge")


class Owner(Enum):
    """Who has the vehicle."""

    PILOT = "the pilot"
    """Hands off: the motors are off, or the R/C started them."""
    STARTING = "starting"
    """The motor switch starts the motors for the bridge (the gesture, nothing else)."""
    BRIDGE = "the bridge"
    """The bridge flies motors it started, or took over once the ramp is done."""
    TAKING_OVER = "taking over"
    """The bridge flies motors the R/C started, its thrust ramping from the pilot's throttle."""
    LETTING_GO = "letting go"
    """A hands-off went out (from any thread); the bridge's cycle hands the vehicle to the
    pilot when it next begins. A cycle under way meanwhile still flies (it commands)."""


class Event(Enum):
    """What happens to the vehicle's ownership."""

    START = "start"
    """The endpoint arms with the motors off: the motor switch starts them."""
    TAKE_OVER = "take over"
    """The endpoint arms (forced) over motors the R/C started."""
    STARTED = "started"
    """LL_STATUS shows the motors the bridge asked for turning."""
    START_FAILED = "start failed"
    """The motor switch gave the start up."""
    RAMPED = "ramped"
    """The take-over's ramp from the pilot's throttle is done."""
    HANDS_OFF = "hands off"
    """A command with every ctrl bit clear went out at once, from any thread (the watchdog,
    a cycle that woke late, the exit path)."""
    HANDED_OVER = "handed over"
    """The cycle begins after a hands-off."""
    LET_GO = "let go"
    """The cycle found a reason to hand the vehicle to the R/C."""
    DISARM = "disarm"
    """The endpoint disarms (the motor switch stops the motors)."""
    RELEASE = "release"
    """The endpoint hands the vehicle to the R/C pilot, the motors untouched."""


_ENDPOINT_OFF = {Event.DISARM: Owner.PILOT, Event.RELEASE: Owner.PILOT}
_LETS_GO = {Event.HANDS_OFF: Owner.LETTING_GO, Event.LET_GO: Owner.PILOT, **_ENDPOINT_OFF}

TRANSITIONS: dict[Owner, dict[Event, Owner]] = {
    Owner.PILOT: {
        Event.START: Owner.STARTING,
        Event.TAKE_OVER: Owner.TAKING_OVER,
        # the pilot has the vehicle already: nothing to let go of, no start to give up
        Event.START_FAILED: Owner.PILOT,
        Event.HANDS_OFF: Owner.PILOT,
        Event.LET_GO: Owner.PILOT,
        **_ENDPOINT_OFF,
    },
    Owner.STARTING: {Event.STARTED: Owner.BRIDGE, Event.START_FAILED: Owner.PILOT, **_LETS_GO},
    Owner.BRIDGE: _LETS_GO,
    Owner.TAKING_OVER: {Event.RAMPED: Owner.BRIDGE, **_LETS_GO},
    Owner.LETTING_GO: {
        Event.HANDED_OVER: Owner.PILOT,
        Event.RAMPED: Owner.LETTING_GO,
        **_LETS_GO,
    },
}
"""Each state's events and the state each leads to; any other event is refused."""

COMMANDING = (Owner.BRIDGE, Owner.TAKING_OVER, Owner.LETTING_GO)
"""The states in which the bridge's cycle flies the motors."""


class Ownership:
    """The vehicle's owner, and what the endpoint is to hear of a change. `update` may be
    called from any thread (a hands-off comes from the watchdog's)."""

    def __init__(self) -> None:
        self.state = Owner.PILOT
        self.ramp: tuple[float, float] | None = None
        """A take-over's (clock time it began, the pilot's throttle [counts]) until the
        ramp is done."""
        self._hands_off_why = ""
        self._reason: str | None = None
        self._lock = threading.Lock()

    @property
    def ours(self) -> bool:
        """The bridge has the vehicle, or is getting it: every state but PILOT."""
        return self.state is not Owner.PILOT

    @property
    def commanding(self) -> bool:
        """The bridge's cycle flies the motors: BRIDGE, TAKING_OVER, or LETTING_GO until its
        cycle begins (a watchdog repeats its hands-off until then)."""
        return self.state in COMMANDING

    def update(
        self,
        event: Event,
        why: str = "",
        *,
        problem: str | None = None,
        ramp: tuple[float, float] | None = None,
    ) -> bool:
        """Take `event` (`why`: the reason for HANDS_OFF and LET_GO; `ramp`: TAKE_OVER's
        start time and the pilot's throttle). Refused (False, logged) when the state does
        not allow it, or when `problem` says why it may not happen (a pre-arm check that
        failed: the endpoint hears it)."""
        with self._lock:
            before = self.state
            after = TRANSITIONS[before].get(event)
            if after is None:
                log.warning("%s refused in %s", event.name, before.name)
                return False
            if problem is not None:
                log.info("%s refused: %s", event.value, problem)
                self._reason = problem
                return False
            self._enter(before, event, after, why, ramp)
            return True

    def take_reason(self) -> str | None:
        """Why the bridge let go or refused an arm since last asked, once; None if it
        did not."""
        with self._lock:
            why, self._reason = self._reason, None
        return why

    def _enter(
        self,
        before: Owner,
        event: Event,
        after: Owner,
        why: str,
        ramp: tuple[float, float] | None,
    ) -> None:
        if event is Event.HANDED_OVER:
            why = self._hands_off_why
        if event in (Event.LET_GO, Event.HANDED_OVER) and before is not Owner.PILOT:
            log.warning("released to the R/C: %s", why)
            self._reason = why
        if event is Event.HANDS_OFF and after is Owner.LETTING_GO:
            self._hands_off_why = why
        if after is Owner.TAKING_OVER:
            self.ramp = ramp
        elif after is not Owner.LETTING_GO or event is Event.RAMPED:
            # LETTING_GO keeps it: the cycle under way when the hands-off came still ramps
            self.ramp = None
        if after is not before:
            log.info("%s -> %s on %s", before.name, after.name, event.name)
        self.state = after
