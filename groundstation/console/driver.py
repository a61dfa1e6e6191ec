"""The console's driver thread: it keeps the flight going when nothing draws.

Every turn it lets the console look at the vehicle (`on_tick`: the flight log's arming
edges, the plotted track, the trajectory's watch). In lockstep (`--speed max`) it is also
the one that advances the vehicle's time, a `LOCKSTEP_TICK` a turn: as fast as it can while
the vehicle is doing something (`racing`), at real time while it waits for the operator, so
that waiting does not drain the battery or trip the vehicle's timeouts in a blink. A mission
drives the time itself while it flies; the driver then only looks.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from common.mavlink.dialect import LandedState, Severity
from common.mavlink.px4 import Px4Mode
from groundstation.console.context import ConsoleContext
from groundstation.console.message_log import LogKind
from groundstation.console.modes import Mode
from groundstation.flight.driver import TimeDriver
from groundstation.flight.session import Session
from groundstation.link.vehicle_link import LinkLost

__all__ = ["LOCKSTEP_TICK", "TRACK_EVERY", "ConsoleDriver"]

log = logging.getLogger("hummingbird.operator")

TRACK_EVERY = 0.05
"""[s] How often the driver looks in real time (and samples the plotted track)."""
LOCKSTEP_TICK = 0.1
"""[s] The driver's step of the vehicle's time in lockstep (a mission steps 0.2 s)."""
RACING_MODES = (Px4Mode.TAKEOFF, Px4Mode.LAND, Px4Mode.RTL)
"""Modes in which fast mode runs as fast as it can."""


class ConsoleDriver:
    """The thread over one session; `on_tick(session)` each turn, `flying(now)`: a trajectory
    is being flown (fast mode races through it)."""

    def __init__(
        self,
        ctx: ConsoleContext,
        session: Session,
        on_tick: Callable[[Session], None],
        flying: Callable[[float], bool],
    ) -> None:
        self.ctx = ctx
        self.session = session
        self.on_tick = on_tick
        self.flying = flying
        self.time = TimeDriver(session.clock, session.streamer, LOCKSTEP_TICK)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="operator", daemon=True)

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self) -> None:
        """End the thread (waiting for it, unless called from it)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(2.0)

    def _run(self) -> None:
        session = self.session
        while not self._stop.is_set():
            try:
                if session.clock.lockstep:
                    started = time.monotonic()
                    with self.ctx.advance_lock:
                        mission = self.ctx.modes.mode == Mode.MISSION
                        if not mission:  # a mission drives the clock itself
                            self.time.step()
                    if mission:
                        time.sleep(0.01)
                    elif not self.racing():
                        time.sleep(max(0.0, LOCKSTEP_TICK - (time.monotonic() - started)))
                else:
                    time.sleep(TRACK_EVERY)
                self.on_tick(session)
            except LinkLost as exc:
                self.ctx.note(LogKind.LINK, str(exc), Severity.ERROR)
                time.sleep(0.5)
            except Exception as exc:  # the console must not die with its driver
                log.exception("operator driver")
                self.ctx.note(LogKind.INFO, f"internal error: {exc}", Severity.ERROR)
                time.sleep(0.5)

    def racing(self) -> bool:
        """In fast mode, time races while the vehicle is doing something (taking off,
        flying a trajectory or a mission, landing, returning) and runs at real time while it
        waits for the operator (on the ground, holding)."""
        if self.ctx.modes.mode == Mode.MISSION:
            return True
        tel = self.session.link.telemetry
        if not tel.armed:
            return False
        if tel.mode in RACING_MODES or tel.landed in (LandedState.TAKEOFF, LandedState.LANDING):
            return True
        return self.flying(self.session.clock.now())
