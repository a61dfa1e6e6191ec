"""Shared fixtures for the simulator's tests: quiet parameters and raw physics records."""

import dataclasses
import math

import numpy as np
import pytest

from common.param_schema import to_record
from sim.dynamics.integrate import LANES, ROTOR_CMD, TILE_ROWS, WIND_W, load_constants, step_tile
from sim.dynamics.rigid_body import NX, ON_GROUND, POS, QUAT, ROTOR
from sim.params import EnvironmentParams, SensorParams, SimParams
from sim.rotation import quat_from_euler

NO_NOISE = SensorParams(imu_noise=False, baro_noise=False, mag_noise=False, gps_noise=False)
NO_WIND = EnvironmentParams(wind=False)


@pytest.fixture
def quiet() -> SimParams:
    """Exact sensors, still air."""
    return SimParams(sensors=NO_NOISE, environment=NO_WIND)


@pytest.fixture
def no_wind() -> SimParams:
    """Default (noisy) sensors, still air."""
    return SimParams(environment=NO_WIND)


def physics(params: SimParams | None = None, **vehicle_changes):
    """(vehicle record, environment record) for calling the physics kernels directly."""
    p = params or SimParams(environment=NO_WIND)
    v = dataclasses.replace(p.vehicle, **vehicle_changes)
    return to_record(v)[0], to_record(p.environment)[0]


def hover_speed(vp, env) -> float:
    """Rotor speed at which four rotors carry the vehicle [rad/s]."""
    return math.sqrt((vp.mass + vp.payload_mass) * env.gravity / (4 * vp.k_thrust))


def step(x: np.ndarray, cmd: np.ndarray, vp, env, dt: float, wind=(0.0, 0.0, 0.0)) -> None:
    """One physics step of the state vector `x` (in place) with rotor commands `cmd` held:
    the vehicle alone in the first lane of a tile."""
    X = np.zeros(TILE_ROWS * LANES)
    rows = X.reshape(TILE_ROWS, LANES)
    rows[:NX, 0] = x
    rows[ROTOR_CMD : ROTOR_CMD + 4, 0] = cmd
    rows[WIND_W : WIND_W + 3, 0] = wind
    load_constants(X, 0, vp, env, dt)
    step_tile(X, 1, dt)
    x[:] = rows[:NX, 0]


def state(pos=(0.0, 0.0, 3.0), euler=(0.0, 0.0, 0.0), rotor=0.0, on_ground=False) -> np.ndarray:
    """A full-model state vector."""
    x = np.zeros(NX)
    x[POS : POS + 3] = pos
    x[QUAT : QUAT + 4] = quat_from_euler(*euler)
    x[ROTOR : ROTOR + 4] = rotor
    x[ON_GROUND] = 1.0 if on_ground else 0.0
    return x
