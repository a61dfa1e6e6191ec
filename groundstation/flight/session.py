"""A ground-station session: the vehicle (an in-process simulated one, or any MAVLink vehicle
at a URL), the link to it, the clock the flight runs on, and the one setpoint streamer that
every flight of the session uses.

With no URL the ground station starts the simulated Hummingbird in a thread of its own,
behind a loopback UDP port (the same MAVLink path as a real vehicle); `--speed max` runs it
in lockstep, the ground station's clock being the vehicle's. Only that path imports the
simulator: a session on a real vehicle loads `common` and the ground station, nothing of
`sim` (tests/test_import_hygiene.py). Shared by `groundstation fly` and the terminal UI.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from common.mavlink.impair import Impairment
from common.mavlink.tlog import TlogWriter
from groundstation.flight.clock import Clock, session_clock
from groundstation.flight.streamer import SetpointStreamer
from groundstation.link.param_client import ParameterClient
from groundstation.link.vehicle_link import VehicleLink

if TYPE_CHECKING:
    from sim.params import SimParams
    from sim.server import InProcessVehicle, ServerConfig

__all__ = ["Session", "open_session", "sim_params"]

CONNECT_TIMEOUT = 20.0
"""Wall seconds to wait for a vehicle's first heartbeat (the first in-process start also
loads the simulator's compiled kernels)."""


@dataclass
class Session:
    """An open connection to a vehicle."""

    link: VehicleLink
    clock: Clock
    streamer: SetpointStreamer
    vehicle: InProcessVehicle | None
    unpin: Pinned | None = None
    """The thread pinned to one core at opening, and its cores, given back at close."""

    def __post_init__(self) -> None:
        self.params = ParameterClient(self.link)
        """The vehicle's parameters."""

    def close(self) -> None:
        """Stop streaming, close the link and stop the in-process vehicle, if any."""
        self.streamer.stop()
        self.link.close()
        if self.vehicle is not None:
            self.vehicle.stop()
        if self.unpin is not None:
            self.unpin.release()
            self.unpin = None


@dataclass(frozen=True)
class Pinned:
    """A thread kept to one core, and the cores to give it back."""

    thread: int  # its native id: the session may be closed from another thread (the UI's)
    cores: set[int]

    def release(self) -> None:
        """Give the thread its cores back (nothing if it has ended)."""
        with contextlib.suppress(OSError):
            os.sched_setaffinity(self.thread, self.cores)


def pin_to_this_core() -> Pinned | None:
    """Keep the calling thread, and the threads it starts from now on, on the core it runs
    on (None if it could not be pinned).

    In lockstep with the in-process vehicle the ground station and the vehicle take turns,
    never running at once: on one core their hand-overs (the GIL, the sockets' wake-ups)
    stay in one cache and skip the cross-core interrupts; the flight takes about a fifth
    less wall time (docs/performance.md). The core it runs on, not a fixed one, so that
    flights in parallel processes usually spread over the cores (not always: two may share
    one for a flight, each then at half speed)."""
    try:
        before = os.sched_getaffinity(0)
        # field 39 of the thread's stat is the core it last ran on; the name may hold spaces
        fields = Path("/proc/thread-self/stat").read_text().rsplit(")", 1)[1].split()
        core = int(fields[36])
        if core not in before or len(before) == 1:
            return None
        os.sched_setaffinity(0, {core})
    except (AttributeError, OSError, ValueError, IndexError):
        return None
    return Pinned(threading.get_native_id(), before)


def sim_params(base: SimParams, wind: bool = True, gps_noise: bool = True) -> SimParams:
    """`base` with the wind and the GPS noise switched as a mission asks."""
    env = dataclasses.replace(base.environment, wind=wind and base.environment.wind)
    sens = dataclasses.replace(base.sensors, gps_noise=gps_noise and base.sensors.gps_noise)
    return base.replace(environment=env, sensors=sens)


def open_session(
    connect: str | None,
    speed: float = 1.0,
    *,
    sim: ServerConfig | None = None,
    tlog: TlogWriter | None = None,
    setpoint_rate: float = 50.0,
    timeout: float | None = None,
    signing_key: bytes | None = None,
    impairment: Impairment | None = None,
) -> Session:
    """Connect to `connect` (a URL), or start the in-process simulated vehicle (`sim`); the
    session's streamer sends at `setpoint_rate` (in real time from its own thread, started
    now, sending nothing until a flight gives it a source). With `signing_key` every message
    is signed and only signed ones are taken (the in-process vehicle gets the key too);
    with `impairment` what is sent suffers it (and what the in-process vehicle sends, or,
    with its `both`, what this end receives). `timeout`: for the first heartbeat
    (`CONNECT_TIMEOUT` as it is when called).

    Raises LinkError (cannot open) or LinkLost (no heartbeat)."""
    vehicle = None
    unpin = None
    if connect is None:
        from sim.server import InProcessVehicle, ServerConfig  # noqa: PLC0415

        cfg = sim or ServerConfig()
        cfg.speed = speed
        cfg.signing_key = signing_key
        # with `both` this end impairs both directions itself: the vehicle's end is clean
        cfg.impairment = impairment.reseeded(1) if impairment and not impairment.both else None
        if cfg.lockstep:
            unpin = pin_to_this_core()  # before the vehicle's and the link's threads start
    link = None
    try:
        if connect is None:
            vehicle = InProcessVehicle(cfg).start()
            connect = vehicle.url
        link = VehicleLink(connect, tlog=tlog, signing_key=signing_key, impairment=impairment)
        link.wait_connected(CONNECT_TIMEOUT if timeout is None else timeout)
        clock = session_clock(link, speed)
    except BaseException:  # LinkError, LinkLost, Ctrl-C: leave nothing running or pinned
        if link is not None:
            link.close()
        if vehicle is not None:
            vehicle.stop()
        if unpin is not None:
            unpin.release()
        raise
    streamer = SetpointStreamer(link, clock, setpoint_rate)
    if not clock.lockstep:
        streamer.start()
    return Session(link, clock, streamer, vehicle, unpin)
