"""Running the bridge: the serial cycle and the PX4-compatible MAVLink endpoint in one loop.

The loop wakes for each serial cycle on an absolute schedule (`PollSchedule.rate`), runs the
backend's cycle and the endpoint's tick; between cycles it waits on the MAVLink links, so a
setpoint is taken the moment it arrives and flown from the next cycle. The endpoint is the
simulated vehicle's (`sim.mavlink.endpoint.Px4Endpoint`): the same telemetry, commands,
parameters, modes and failsafes, with the backend in place of the simulator.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from common.asctec import units
from common.asctec.gesture import Gesture
from common.mavlink.dialect import Severity
from sim.bridge.backend import BridgeBackend
from sim.bridge.llp_link import BridgeError, LlpLink, open_serial
from sim.bridge.schedule import PollSchedule
from sim.mavlink.endpoint import Px4Endpoint
from sim.mavlink.host import DEFAULT_LINKS, EndpointHost
from sim.params import SimParams

__all__ = ["BridgeConfig", "BridgeServer"]

log = logging.getLogger("hummingbird.bridge")

CONTROL_BY = 0.97
"""The command goes out when the IMU reply is in, or at this fraction of the cycle. At
57600 baud a reply behind a GPS frame and a status frame arrives 22-24 ms into a 25 ms
cycle: with 0.9 one command in twenty was computed on the old sample, none with 0.97."""
WAKE = 0.001
"""How often [s] the loop looks for the IMU reply while it waits on MAVLink."""
FIRST_FIX_WAIT = 30.0
"""Seconds the bridge waits for the vehicle's first GPS fix (its local origin)."""


@dataclass
class BridgeConfig:
    """How to start the bridge."""

    serial_url: str
    baud: int = 57600
    links: list[str] = field(default_factory=lambda: list(DEFAULT_LINKS))
    sysid: int = 1
    axes: units.Axes = "ned"
    gesture: Gesture = "sdk"
    params: SimParams = field(default_factory=SimParams)
    tlog: Path | None = None
    home: tuple[float, float, float] | None = None
    """The local origin (lat, lon, alt); None: the vehicle's first GPS fix."""


class BridgeServer:
    """The serial link, the backend and the endpoint; `run()` serves until `stop()`."""

    def __init__(self, config: BridgeConfig) -> None:
        if not 1 <= config.sysid <= 254:
            raise BridgeError(f"system id {config.sysid} is out of range 1-254")
        self.config = config
        self.schedule = PollSchedule(config.baud)
        self.host = EndpointHost(config.links, config.sysid, config.tlog)
        try:
            self.link = LlpLink(open_serial(config.serial_url, config.baud))
        except BridgeError:
            self.host.close()
            raise
        self.backend = BridgeBackend(
            self.link, self.schedule, config.params, config.axes, config.gesture, config.home
        )

    @property
    def endpoint(self) -> Px4Endpoint | None:
        """The MAVLink endpoint, once the vehicle's origin is known."""
        return self.host.endpoint

    def stop(self) -> None:
        """Ask the loop to end."""
        self.host.stop()

    def close(self) -> None:
        """Stop the serial reader and close every link."""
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
            self._loop()
        finally:
            self.close()

    def _loop(self) -> None:
        ep = self.host.endpoint
        assert ep is not None
        period = 1.0 / self.schedule.rate
        due = time.monotonic()
        reported = None
        fresh = self.link.imu_fresh
        while not self.host.stopping:
            self.backend.poll()
            self._serve_until(due + CONTROL_BY * period, fresh.is_set)
            self.backend.control()
            ep.tick()
            if self.backend.problem and self.backend.problem != reported:
                reported = self.backend.problem
                ep.statustext(Severity.WARNING, reported)
            due += period
            if time.monotonic() - due > 0.5:  # far behind (suspended): start afresh
                due = time.monotonic()
            self._serve_until(due)

    def _serve_until(self, deadline: float, done: Callable[[], bool] | None = None) -> None:
        """Take MAVLink messages as they come until `deadline` or `done()`."""
        while not self.host.stopping and not (done is not None and done()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            self.host.wait(min(remaining, WAKE) if done is not None else remaining)
