"""Scripted vehicle states for the autopilot's parts (commander, navigator), and the
simulated vehicle in lockstep with a client for the endpoint's tests (`sim`)."""

import math

import numpy as np
import pytest

from autopilot.vehicle_backend import GpsReport, VehicleState
from sim.battery import BatteryState
from sim.rotation import quat_from_euler
from tests.autopilot.endpoint_harness import start


def vehicle_state(
    t: float, pos=(0.0, 0.0, 0.0), landed: bool = False, charge: float = 0.9, yaw: float = 0.0
) -> VehicleState:
    """What a backend would report: at `pos` (world ENU), still, level, heading `yaw`."""
    p = np.array(pos, dtype=float)
    return VehicleState(
        time=t,
        pos_enu=p,
        vel_enu=np.zeros(3),
        q_enu_flu=quat_from_euler(0.0, 0.0, yaw),
        euler_enu=(0.0, 0.0, yaw),
        omega_flu=np.zeros(3),
        baro_height=p[2],
        gps=GpsReport(p.copy(), np.zeros(3), 3, 10, 0.8, 1),
        battery=BatteryState(12.0, 2.0, charge, 100.0),
        armed=True,
        landed=landed,
        estimator_ok=True,
        thrust=0.3,
        vel_sp_enu=np.full(3, math.nan),
        att_sp_enu=(0.0, 0.0, yaw),
    )


@pytest.fixture
def sim():
    vehicle, client = start()
    client.run(2.0)  # let the estimator settle and the GPS get its first fixes
    yield vehicle, client
    client.close()
    vehicle.stop()
