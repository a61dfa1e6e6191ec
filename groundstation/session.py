"""A ground-station session: the vehicle (an in-process simulated one, or any MAVLink vehicle
at a URL), the link to it, and the clock the flight runs on.

With no URL the ground station starts the simulated Hummingbird in a thread of its own,
behind a loopback UDP port (the same MAVLink path as a real vehicle); `--speed max` runs it
in lockstep, the ground station's clock being the vehicle's. Shared by `groundstation fly`
and the terminal UI.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from common.mavlink.tlog import TlogWriter
from groundstation.clock import LockstepClock, WallClock
from groundstation.link import LinkLost, VehicleLink
from sim.mavlink.server import InProcessVehicle, ServerConfig
from sim.params import SimParams

__all__ = ["Session", "open_session", "sim_params"]

CONNECT_TIMEOUT = 20.0
"""Wall seconds to wait for a vehicle's first heartbeat (the first in-process start also
loads the simulator's compiled kernels)."""


@dataclass
class Session:
    """An open connection to a vehicle."""

    link: VehicleLink
    clock: WallClock | LockstepClock
    vehicle: InProcessVehicle | None

    def close(self) -> None:
        """Close the link and stop the in-process vehicle, if any."""
        self.link.close()
        if self.vehicle is not None:
            self.vehicle.stop()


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
    timeout: float = CONNECT_TIMEOUT,
) -> Session:
    """Connect to `connect` (a URL), or start the in-process simulated vehicle (`sim`).

    Raises LinkError (cannot open) or LinkLost (no heartbeat)."""
    vehicle = None
    if connect is None:
        cfg = sim or ServerConfig()
        cfg.speed = speed
        vehicle = InProcessVehicle(cfg).start()
        connect = vehicle.url
    link = VehicleLink(connect, tlog=tlog)
    try:
        link.wait_connected(timeout)
        clock = LockstepClock(link) if math.isinf(speed) else WallClock(speed)
        link.clock = clock
    except LinkLost:
        link.close()
        if vehicle is not None:
            vehicle.stop()
        raise
    return Session(link, clock, vehicle)
