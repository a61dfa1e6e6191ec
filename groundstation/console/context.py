"""What the console's parts share: the session, the mode, the message log, the limits, the
vehicle's parameters as read; where the flight's coordinates start; and how an action's
refusal reaches the message log (`records_refusal`).

The parts (`actions`, `trajectory`, `driver`, `flight_record`) each hold the context, and
the operator (`operator`) makes it and them.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Concatenate, ParamSpec, Protocol, TypeVar

import numpy as np

from common.mavlink.dialect import LandedState, Severity
from groundstation.console.api import Refused
from groundstation.console.message_log import LogKind, MessageLog
from groundstation.console.modes import Mode, ModeMachine
from groundstation.flight.session import Session
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.mission.settings import Safety

__all__ = ["ConsoleContext", "records_refusal"]


class ConsoleContext:
    """The state every part of the console reads; `session` is set once connected."""

    def __init__(self, safety: Safety, takeoff_height: float = 3.0) -> None:
        self.safety = safety
        self.fence = safety.fence
        self.takeoff_height = takeoff_height
        self.modes = ModeMachine()
        self.messages = MessageLog()
        self.session: Session | None = None
        self.parameters: dict[str, float] = {}
        self.mission_name: str | None = None
        """The mission flying (mode MISSION)."""
        self.overrides = 0
        """Holds, lands, returns and kills asked for: a take-off under way yields to one."""
        self.lock = threading.RLock()
        self.advance_lock = threading.Lock()
        """Held while the driver thread advances the flight's time (lockstep): a mission,
        which drives it itself, begins once it is free."""

    def note(self, kind: LogKind, text: str, severity: int = Severity.INFO) -> None:
        """Add a line to the message log."""
        self.messages.note(kind, text, severity)

    def need(self) -> tuple[Session, VehicleTelemetry]:
        """The session and its telemetry, or Refused: not connected, or a mission flies."""
        if self.session is None:
            raise Refused("not connected (press c)")
        if self.modes.mode == Mode.MISSION:
            raise Refused(f"mission {self.mission_name} is flying: abort it first (x)")
        return self.session, self.session.link.telemetry

    def override(self) -> None:
        """Count a hold, land, return or kill (a take-off under way yields to it)."""
        with self.lock:
            self.overrides += 1

    def home(self) -> np.ndarray:
        """Where this flight's coordinates start (world ENU): where the vehicle armed, or
        the vehicle's home before that."""
        tel = self.session.link.telemetry if self.session else None
        if tel is not None and tel.armed_at_enu is not None:
            return tel.armed_at_enu
        if tel is not None and tel.home_enu is not None:
            return tel.home_enu
        return np.zeros(3)

    def start_point(self) -> tuple[float, float, float]:
        """Where a trajectory started now would begin (relative to home): the vehicle, or
        above home at the take-off height when it is not flying."""
        tel = self.session.link.telemetry if self.session else None
        if (
            tel is None
            or not tel.armed
            or tel.landed != LandedState.IN_AIR
            or not np.all(np.isfinite(tel.pos_enu))
        ):
            return (0.0, 0.0, self.takeoff_height)
        x, y, z = (tel.pos_enu - self.home()).tolist()
        return (x, y, z)


class HasContext(Protocol):
    """A part of the console."""

    ctx: ConsoleContext


P = ParamSpec("P")
R = TypeVar("R")
H = TypeVar("H", bound=HasContext)


def records_refusal(
    what: str,
) -> Callable[[Callable[Concatenate[H, P], R]], Callable[Concatenate[H, P], R]]:
    """An action whose refusal goes to the message log as "`what`: reason" (once, however
    deep the actions call each other) before it reaches the caller."""

    def wrap(action: Callable[Concatenate[H, P], R]) -> Callable[Concatenate[H, P], R]:
        @functools.wraps(action)
        def act(self: H, *args: P.args, **kwargs: P.kwargs) -> R:
            try:
                return action(self, *args, **kwargs)
            except Refused as exc:
                if not exc.noted:
                    exc.noted = True
                    self.ctx.note(LogKind.REFUSED, f"{what}: {exc}", Severity.WARNING)
                raise

        return act

    return wrap
