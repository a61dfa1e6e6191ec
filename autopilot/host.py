"""The MAVLink side of a vehicle process: its links, its tlog and its endpoint, and the
waiting on them between the vehicle's steps.

Both vehicles use it: the simulator's server (`sim.server`: paced or lockstep) and
the Hummingbird bridge (`bridge.server`: one serial cycle at a time). The host opens the
links first, so that a bad URL fails before anything else starts, and makes the endpoint
when the vehicle is ready (the bridge waits for its first GPS fix, which is its origin).
The loop that advances the vehicle is its owner's; between steps it calls `wait(timeout)`,
which handles every message the moment it arrives.
"""

from __future__ import annotations

import logging
import select
import threading
import time
from pathlib import Path
from typing import Protocol

from autopilot.endpoint import Px4Endpoint
from autopilot.vehicle_backend import VehicleBackend
from common.mavlink.impair import Impairment
from common.mavlink.links import Link, LinkError, parse_link
from common.mavlink.signing import ReplayTable
from common.mavlink.tlog import TlogWriter
from common.waker import Waker

__all__ = ["DEFAULT_LINKS", "ONBOARD_PORT", "EndpointHost"]

log = logging.getLogger("hummingbird.vehicle")

DEFAULT_LINKS = ("udpout:127.0.0.1:14540", "udpout:127.0.0.1:14550")
"""Where a vehicle sends when told nothing: PX4 SITL's offboard-API and ground-station ports."""
ONBOARD_PORT = 14540
"""Links to this port stream at PX4's onboard rates (it is the offboard-API port)."""
SAVE_EVERY = 10.0
"""[s] How often the signed streams' timestamps are written down (and at the end)."""


class HostConfig(Protocol):
    """What a vehicle's server configuration says about its MAVLink side."""

    links: list[str]
    sysid: int
    tlog: Path | None
    gcs_sysid: int | None
    signing_key: bytes | None
    impairment: Impairment | None


class EndpointHost:
    """The links of one vehicle (opened now), and its endpoint (made by `serve`)."""

    def __init__(
        self,
        urls: list[str],
        sysid: int,
        tlog: Path | None = None,
        *,
        gcs_sysid: int | None = None,
        signing_key: bytes | None = None,
        impairment: Impairment | None = None,
    ) -> None:
        """Open the links of `urls`; the endpoint (made by `serve`) obeys only ground station
        `gcs_sysid` if given, and only messages signed with `signing_key` if given; what it
        sends suffers `impairment` if given."""
        if not 1 <= sysid <= 254:
            raise ValueError(f"system id {sysid} is out of range 1-254")
        self.sysid = sysid
        self.tlog_path = tlog
        self.gcs_sysid = gcs_sysid
        self.signing_key = signing_key
        self.replays = ReplayTable.kept_for(signing_key, sysid) if signing_key else None
        """The signed streams' newest timestamps, shared by the links, kept across restarts."""
        self._saved = time.monotonic()
        self.links: list[Link] = []
        self.endpoint: Px4Endpoint | None = None  # before the links: close() reads it
        self._waker = Waker()  # stop() ends a wait under way at once
        try:
            for url in urls:
                self.links.append(Link(url, sysid, 1, signing_key, impairment, self.replays))
        except LinkError:
            self.close()
            raise
        self.onboard = {i for i, url in enumerate(urls) if parse_link(url).port == ONBOARD_PORT}
        self._stop = threading.Event()

    @classmethod
    def of(cls, config: HostConfig) -> EndpointHost:
        """The links of a server's configuration (the simulated vehicle's, the bridge's)."""
        return cls(
            config.links,
            config.sysid,
            config.tlog,
            gcs_sysid=config.gcs_sysid,
            signing_key=config.signing_key,
            impairment=config.impairment,
        )

    def serve(
        self, backend: VehicleBackend, origin: tuple[float, float, float], now: float
    ) -> Px4Endpoint:
        """Put the vehicle on the links: its endpoint, with `origin` (lat, lon, alt AMSL) as
        the local origin and `now` as the vehicle's time."""
        tlog = TlogWriter(self.tlog_path) if self.tlog_path else None
        self.endpoint = Px4Endpoint(
            backend,
            self.links,
            sysid=self.sysid,
            origin=origin,
            onboard=self.onboard,
            tlog=tlog,
            now=now,
            gcs_sysid=self.gcs_sysid,
            signing_key=self.signing_key,
            replays=self.replays,
        )
        return self.endpoint

    def stop(self) -> None:
        """Ask the owner's loop to end (`stopping` turns true; a wait returns at once)."""
        self._waker.wake()  # first: the loop closes the waker once it sees `stopping`
        self._stop.set()

    @property
    def stopping(self) -> bool:
        """stop() was called."""
        return self._stop.is_set()

    def wait(self, timeout: float) -> bool:
        """Wait up to `timeout` s of wall time for a message on any link; handle what came
        (a fresh snapshot of the vehicle first). True if something came."""
        fds = [ln.fileno() for ln in self.links]
        waker = self._waker.fileno()
        try:
            ready, _, _ = select.select([*fds, waker], [], [], max(0.0, timeout))
        except (OSError, ValueError):
            time.sleep(max(0.0, timeout))
            ready = fds
        ready = [fd for fd in ready if fd != waker]
        if ready and self.endpoint is not None:
            self.endpoint.refresh()
            self.endpoint.poll()
        if self.replays is not None and time.monotonic() - self._saved > SAVE_EVERY:
            self._save_replays()
        return bool(ready)

    def _save_replays(self) -> None:
        self._saved = time.monotonic()
        if self.replays is None:
            return
        try:
            self.replays.save()
        except OSError as exc:  # replays within a minute of a restart would then pass
            log.warning("signing timestamps not kept: %s", exc)

    def close(self) -> None:
        """Close the links and the tlog; keep the signing timestamps."""
        self._waker.close()
        self._save_replays()
        if self.endpoint is not None:
            self.endpoint.close()
            return
        for link in self.links:
            link.close()
