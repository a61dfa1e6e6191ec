"""Running the bridge: the serial cycle and the PX4-compatible MAVLink endpoint in one loop.

The loop wakes for each serial cycle on an absolute schedule (`PollSchedule.rate`), runs the
backend's cycle and the endpoint's tick; between cycles it waits on the MAVLink links, so a
setpoint is taken the moment it arrives and flown from the next cycle. The endpoint is the
simulated vehicle's (`autopilot.endpoint.Px4Endpoint`): the same telemetry, commands,
parameters, modes and failsafes, with the backend in place of the simulator.

The kernels the bridge's cycle calls are compiled (or loaded from the cache) before the first
command goes out (`bridge.kernels`): compiled in the first commanded cycle they would stall
the loop.

Letting go is never left to chance: a watchdog thread sends a hands-off command (every ctrl
bit clear) when the loop has not commanded for `WATCHDOG` seconds, the loop lets go when it
wakes `LAG_LIMIT` late, and every exit (Ctrl-C, SIGTERM, an exception) sends one and drains
the port before closing it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from asctec import units
from asctec.gesture import Gesture
from autopilot.endpoint import Px4Endpoint
from autopilot.host import DEFAULT_LINKS, EndpointHost
from bridge.backend import BridgeBackend
from bridge.check_file import CheckFile
from bridge.kernels import prepare_kernels
from bridge.llp_link import BridgeError, LlpLink, open_serial
from bridge.param_file import ParamFile
from bridge.safety import BridgeSafety
from bridge.schedule import PollSchedule
from common.mavlink.dialect import Severity
from common.mavlink.impair import Impairment
from sim.params import SimParams

__all__ = ["BridgeConfig", "BridgeServer", "watchdog_check"]

log = logging.getLogger("hummingbird.bridge")

CONTROL_BY = 0.97
"""The command goes out when the IMU reply is in, or at this fraction of the cycle. At
57600 baud a reply behind a GPS frame and a status frame arrives 22-24 ms into a 25 ms
cycle: with 0.9 one command in twenty is computed on the old sample, with 0.97 none."""
WAKE = 0.001
"""How often [s] the loop looks for the IMU reply while it waits on MAVLink."""
FIRST_FIX_WAIT = 30.0
"""Seconds the bridge waits for the vehicle's first GPS fix (its local origin)."""
WATCHDOG = 0.2
"""Seconds without a command, while the bridge flies, after which the watchdog lets go."""
LAG_LIMIT = 0.25
"""A cycle that starts this late [s] lets go: the bridge has not been flying the vehicle."""


@dataclass
class BridgeConfig:
    """How to start the bridge."""

    serial_url: str
    baud: int = 57600
    links: list[str] = field(default_factory=lambda: list(DEFAULT_LINKS))
    sysid: int = 1
    gcs_sysid: int | None = None
    """Obey only this ground station's system id (None: any)."""
    signing_key: bytes | None = None
    """Accept only messages signed with this key, and sign all (None: no signing)."""
    impairment: Impairment | None = None
    """What the vehicle sends suffers this (a bad radio, on purpose; None: nothing)."""
    axes: units.Axes = "ned"
    gesture: Gesture = "sdk"
    params: SimParams = field(default_factory=SimParams)
    tlog: Path | None = None
    home: tuple[float, float, float] | None = None
    """The local origin (lat, lon, alt); None: the vehicle's first GPS fix."""
    check: CheckFile | None = None
    """The vehicle's props-off check (its axes and gesture win over `axes` and `gesture`)."""
    unchecked: bool = False
    allow_takeover: bool = False
    param_file: Path | None = None
    """Where the parameters are kept across restarts (None: in memory only); `params` is
    what it held at start."""


class BridgeServer:
    """The serial link, the backend and the endpoint; `run()` serves until `stop()`."""

    def __init__(self, config: BridgeConfig) -> None:
        if not 1 <= config.sysid <= 254:
            raise BridgeError(f"system id {config.sysid} is out of range 1-254")
        self.config = config
        self.schedule = PollSchedule(config.baud)
        self.host = EndpointHost.of(config)
        try:
            self.link = LlpLink(open_serial(config.serial_url, config.baud))
        except BridgeError:
            self.host.close()
            raise
        check = config.check.vehicle if config.check else None
        axes = cast(units.Axes, check.axes) if check else config.axes  # validated by the file
        self.kernels_time = prepare_kernels(config.params, axes)  # before any command
        log.info("kernels ready in %.1f s", self.kernels_time)
        self.backend = BridgeBackend(
            self.link,
            self.schedule,
            config.params,
            axes,
            cast(Gesture, check.gesture) if check else config.gesture,
            config.home,
            safety=BridgeSafety(config.check, config.unchecked, config.allow_takeover),
            param_file=ParamFile(config.param_file) if config.param_file else None,
        )
        self._watch_stop = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="bridge watchdog", daemon=True)

    @property
    def endpoint(self) -> Px4Endpoint | None:
        """The MAVLink endpoint, once the vehicle's origin is known."""
        return self.host.endpoint

    def stop(self) -> None:
        """Ask the loop to end."""
        self.host.stop()

    def close(self) -> None:
        """Let go, stop the serial reader and close every link."""
        self._watch_stop.set()
        if self._watchdog.is_alive():
            self._watchdog.join(1.0)
        self.backend.hands_off("the bridge is stopping")
        self.link.drain()
        self.link.close()
        log.info("serial: %s", self.link.summary())
        self.host.close()

    def wait_for_origin(self, timeout: float = FIRST_FIX_WAIT) -> tuple[float, float, float]:
        """Cycle (motors untouched) until the vehicle has a 3D fix; its place is the origin."""
        end = time.monotonic() + timeout
        period = 1.0 / self.schedule.rate
        while not self.host.stopping:
            self.backend.cycle()
            origin = self.backend.estimator.origin
            if origin is not None and self.backend.estimator.initialized:
                return origin
            if time.monotonic() > end:
                heard = (
                    "no telemetry at all"
                    if self.link.counters.frames == 0
                    else "telemetry but no 3D GPS fix"
                )
                raise BridgeError(
                    f"serial {self.config.serial_url}: {heard} within "
                    f"{timeout:g} s (baud {self.config.baud}?)"
                )
            time.sleep(period)
        raise BridgeError("stopped before the vehicle had a GPS fix")

    def run(self) -> None:
        """Serve until `stop()`; closes everything on the way out."""
        try:
            origin = self.wait_for_origin()
            self.host.serve(self.backend, origin, self.backend.time)
            log.info(
                "bridge up: origin %.7f, %.7f, %.1f m; %g Hz serial cycle",
                *origin,
                self.schedule.rate,
            )
            if self.backend.motors_on and self.config.home is None:
                self.backend.notice(
                    Severity.CRITICAL,
                    "Origin taken with the motors on (a restart in flight?): home is here, "
                    "not the take-off point; restart with --home",
                )
            self._watchdog.start()
            self._loop()
        finally:
            self.close()

    def _loop(self) -> None:
        ep = self.host.endpoint
        assert ep is not None
        period = 1.0 / self.schedule.rate
        due = time.monotonic()
        fresh = self.link.imu_fresh
        while not self.host.stopping:
            late = time.monotonic() - due
            if late > LAG_LIMIT:
                if self.backend.commanding:
                    self.backend.hands_off(f"the bridge's loop fell {late:.2f} s behind")
                due = time.monotonic()  # start afresh
            self.backend.poll()
            self._serve_until(due + CONTROL_BY * period, fresh.is_set)
            self.backend.control()
            ep.tick()
            for severity, text in self.backend.take_notices():
                ep.statustext(severity, text)
            due += period
            self._serve_until(due)

    def _watch(self) -> None:
        while not self._watch_stop.wait(WATCHDOG / 4):
            watchdog_check(self.backend)

    def _serve_until(self, deadline: float, done: Callable[[], bool] | None = None) -> None:
        """Take MAVLink messages as they come until `deadline` or `done()`."""
        while not self.host.stopping and not (done is not None and done()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            self.host.wait(min(remaining, WAKE) if done is not None else remaining)


def watchdog_check(backend: BridgeBackend) -> bool:
    """The watchdog's look: hands off if the bridge flies the vehicle and its loop has not
    commanded for `WATCHDOG` seconds (True: it let go)."""
    quiet = backend.clock() - backend.last_write
    if backend.commanding and quiet > WATCHDOG:
        backend.hands_off(f"the bridge's loop stalled ({quiet:.2f} s without a command)")
        return True
    return False
