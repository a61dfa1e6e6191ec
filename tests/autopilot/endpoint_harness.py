"""The simulated vehicle in lockstep and a raw pymavlink client, for the endpoint's tests:
starting the pair, taking off, reading the mode and what the vehicle said."""

import math

from common.mavlink.dialect import mavlink
from common.mavlink.px4 import Px4Mode
from sim.params import SimParams
from sim.server import InProcessVehicle, ServerConfig
from tests.autopilot.mavlink_client import Client
from tests.sim.conftest import NO_WIND

M = mavlink
ACCEPTED, REJECTED, DENIED, UNSUPPORTED = (
    M.MAV_RESULT_ACCEPTED,
    M.MAV_RESULT_TEMPORARILY_REJECTED,
    M.MAV_RESULT_DENIED,
    M.MAV_RESULT_UNSUPPORTED,
)
NAN7 = [math.nan] * 7


def start(params: SimParams | None = None, sysid: int = 1, seed: int = 1):
    cfg = ServerConfig(
        speed=math.inf, sysid=sysid, seed=seed, params=params or SimParams(environment=NO_WIND)
    )
    vehicle = InProcessVehicle(cfg).start()
    return vehicle, Client(vehicle.url, target=sysid)


def mode_of(hb) -> Px4Mode:
    return Px4Mode.from_custom_mode(hb.custom_mode)


def take_off(c: Client, height: float = 3.0) -> None:
    c.conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", height, M.MAV_PARAM_TYPE_REAL32)
    c.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *NAN7).result == ACCEPTED
    c.run(height / 1.0 + 4.0)


def statustexts(c: Client) -> list[str]:
    return [m.text for m in c.received if m.get_type() == "STATUSTEXT"]
