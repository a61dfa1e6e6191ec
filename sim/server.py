"""Running a simulated vehicle on MAVLink: the loop that advances it and serves its endpoint.

Paced (`speed` finite): the vehicle advances in ticks of `TICK_STEPS` ms, each at its wall
time (`sim.clock.Pacer`); between ticks the loop waits on the links, so a command is handled
the moment it arrives. Lockstep (`speed` infinite, `--speed max`): the vehicle's time stands
still until a lockstep client (the ground station in fast mode) grants it a span with
`LOCKSTEP_COMMAND`; it then runs that span as fast as the CPU allows, streaming telemetry on
its own clock, and acknowledges with the time reached. Everything the client sends between
grants takes effect at the same simulated instant, and setpoints stamped with a later
time_boot_ms at that time, so a client may send a grant's worth of setpoints ahead and a
seed gives the same flight every time. While it waits for its first grant the vehicle still
sends a heartbeat every second of wall time, so that it can be found.

`VehicleServer` owns the vehicle, its backend and its endpoint; `InProcessVehicle` runs one
in a thread behind a loopback UDP port, for the ground station when no --connect is given.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.commands import CommandArgs
from autopilot.host import DEFAULT_LINKS, EndpointHost
from autopilot.lockstep import Grant
from autopilot.outcomes import DENIED, Outcome
from common.mavlink.dialect import mavlink
from common.mavlink.impair import Impairment
from common.mavlink.links import Link
from common.mavlink.px4 import LOCKSTEP_COMMAND
from sim.backend import SimBackend
from sim.clock import Pacer
from sim.params import SimParams
from sim.reduced import ReducedParams
from sim.vehicle import Model, SimVehicle

__all__ = ["SHANGHAI", "InProcessVehicle", "ServerConfig", "VehicleServer"]

log = logging.getLogger("hummingbird.vehicle")

TICK_STEPS = 4
"""Control steps (ms) between two endpoint ticks in real time: commands take effect within."""
LOCKSTEP_TICK_STEPS = 20
"""Span between two endpoint ticks in lockstep (the commander's 50 Hz), shorter only for a
stream faster than that or a stamped setpoint; a message due within a tick goes at its end
(rates stay exact on average)."""
SHANGHAI = (31.0252, 121.4337, 5.0)
"""Default home (latitude, longitude, altitude AMSL): Shanghai Jiao Tong University."""
WAIT = 0.05
"""[s] Longest wait on the links before looking at the clock again (`stop()` ends it)."""
GRANT_MAX_MS = 60_000
"""The longest span a lockstep grant may ask for [ms of vehicle time]: the ground station's
are 100-200 ms, a test client's up to a minute; one of 2^31 ms would run the vehicle for
weeks of its time."""
GRANT_POLL_MS = 1_000
"""[ms of vehicle time] Within a long grant, the links are read this often."""


@dataclass
class ServerConfig:
    """How to start a simulated vehicle on MAVLink."""

    links: list[str] = field(default_factory=lambda: list(DEFAULT_LINKS))
    speed: float = 1.0
    sysid: int = 1
    gcs_sysid: int | None = None
    """Obey only this ground station's system id (None: any)."""
    signing_key: bytes | None = None
    """Accept only messages signed with this key, and sign all (None: no signing)."""
    impairment: Impairment | None = None
    """What the vehicle sends suffers this (a bad radio, on purpose; None: nothing)."""
    seed: int = 0
    home: tuple[float, float, float] = SHANGHAI
    params: SimParams = field(default_factory=SimParams)
    model: Model = "full"
    reduced_params: ReducedParams | None = None
    """The reduced model's loops (None: the paper's, eq. 14)."""
    tlog: Path | None = None

    @property
    def lockstep(self) -> bool:
        """Time advances only when a lockstep client grants it."""
        return math.isinf(self.speed)


class VehicleServer:
    """A simulated Hummingbird behind its PX4-compatible endpoint, and the loop running it."""

    def __init__(self, config: ServerConfig) -> None:
        self.config = config
        self.host = EndpointHost.of(config)
        try:
            self.vehicle = SimVehicle(
                config.params,
                seed=config.seed,
                model=config.model,
                reduced_params=config.reduced_params,
            )
            self.vehicle.warm_up()
        except BaseException:
            self.host.close()
            raise
        self.backend = SimBackend(self.vehicle)
        self.endpoint = self.host.serve(self.backend, config.home, self.vehicle.time)
        if config.lockstep:
            self.endpoint.commands.extra[LOCKSTEP_COMMAND] = self._on_grant
            self.endpoint.serve_stamped()
        self._grant: Grant | None = None
        self._granted_once = False
        self._granter: tuple[int, tuple[int, int]] | None = None
        """(link, system and component) of the lockstep client: the first to grant."""

    # -- control ------------------------------------------------------------------------

    def stop(self) -> None:
        """Ask the loop to end (it does at once)."""
        self.host.stop()

    @property
    def stopping(self) -> bool:
        """stop() was called."""
        return self.host.stopping

    def run(self) -> None:
        """Serve until `stop()`; closes links and the log on the way out."""
        try:
            self.endpoint.tick()
            if self.config.lockstep:
                self._lockstep_loop()
            else:
                self._paced_loop()
        finally:
            self.host.close()

    # -- the two loops ------------------------------------------------------------------

    def _advance_tick(self, steps: int = TICK_STEPS, flush: bool = True) -> None:
        self.backend.advance(steps)
        self.endpoint.tick(flush)

    def _paced_loop(self) -> None:
        pacer = Pacer(self.config.speed)
        pacer.restart(self.vehicle.time)
        while not self.stopping:
            due = pacer.wall_due(self.vehicle.time + TICK_STEPS * 1e-3)
            while not self.stopping:
                remaining = due - time.monotonic()
                if remaining <= 0:
                    break
                self.host.wait(min(remaining, WAIT))
            if self.stopping:
                return
            self._advance_tick()
            self.endpoint.poll()

    def _on_grant(self, args: CommandArgs, link: Link) -> Outcome | None:
        granter = (id(link), args.src)
        if self._granter is not None and granter != self._granter:
            return Outcome(DENIED, "lockstep: another client grants the time")
        value = args.params[4] if args.is_int else args.p(1)
        now = self.vehicle.step_index
        if not (math.isfinite(value) and value <= now + GRANT_MAX_MS):
            return Outcome(DENIED, f"lockstep: a grant of at most {GRANT_MAX_MS} ms")
        self._granter = granter
        self._grant = Grant(max(int(value), now), args.src, link)
        return None  # acknowledged when reached (at once if it is already there)

    def _lockstep_loop(self) -> None:
        last_beat = -math.inf
        log.info("lockstep: waiting for a ground station to grant time (--speed max)")
        ep = self.endpoint
        stamped = ep.stamped
        assert stamped is not None  # lockstep serves stamped setpoints
        while not self.stopping:
            if self._grant is None:
                if not self._granted_once and time.monotonic() - last_beat >= 1.0:
                    last_beat = time.monotonic()
                    ep.send(ep.telemetry.heartbeat(ep.state))
                    ep.flush()
                self.host.wait(WAIT)
                continue
            self._granted_once = True
            grant, self._grant = self._grant, None
            polled = self.vehicle.step_index
            while self.vehicle.step_index < grant.target_ms and not self.stopping:
                if self.vehicle.step_index - polled >= GRANT_POLL_MS:  # not deaf for long
                    polled = self.vehicle.step_index
                    ep.poll()
                k = self.vehicle.step_index
                tick = min(LOCKSTEP_TICK_STEPS, max(1, ep.fastest_interval_ms()))
                end = (k // tick + 1) * tick
                due = stamped.next_ms()
                if due is not None and due > k:
                    end = min(end, due)
                self._advance_tick(min(end, grant.target_ms) - k, flush=False)
            ack = mavlink.MAVLink_command_ack_message(
                LOCKSTEP_COMMAND,
                mavlink.MAV_RESULT_ACCEPTED,
                0,
                self.vehicle.step_index,
                *grant.src,
            )
            ep.send(ack, grant.link)
            ep.flush()  # the span's telemetry (full datagrams went already)


class InProcessVehicle:
    """A simulated vehicle in a thread of this process, on a loopback UDP port.

    `url` is what a ground station connects to (it must send first, as to any udpin)."""

    def __init__(self, config: ServerConfig | None = None) -> None:
        cfg = config or ServerConfig()
        cfg.links = ["udpin:127.0.0.1:0"]
        self.server = VehicleServer(cfg)
        link = self.server.host.links[0]
        # the ground station's reader shares this process's GIL (and, pinned, its core):
        # a lockstep grant's telemetry goes at the grant's end, in one wake-up of the reader
        link.hold = True
        port = link.local_port()
        self.url = f"udpout:127.0.0.1:{port}"
        self._thread = threading.Thread(target=self.server.run, name="sim vehicle", daemon=True)

    def start(self) -> InProcessVehicle:
        """Start serving; returns self."""
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop and wait for the thread."""
        self.server.stop()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def __enter__(self) -> InProcessVehicle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
