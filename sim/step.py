"""The 1 kHz lockstep loop of the simulated vehicles: sensors -> estimator -> cascade -> plant.

`run_steps` advances one tile of vehicles (up to `LANES`, `sim.dynamics.integrate`) by n
control steps: their rows of every array of a `StepArrays`, the one declaration of what the
step reads and writes. A `SimVehicle` is a batch of one, its own arrays with one tile; a
`VehicleBatch` runs the same kernel on each of its tiles (`sim.batch.run_batch`). Each
vehicle's noise is drawn in the kernel from its own seeded streams (`sim.noise`), a row per
stream per step, so runs are bit-identical for a seed whatever the chunking or the batching.

Per step k (time k dt), vehicle by vehicle: the sensors due at k sample the true state (the
IMU every step, the others at their rates, late by their latencies); the estimator updates;
the cascade computes the rate commands u and thrust U1 from the setpoint; the low-level
processor maps u to torques K_a I u (eq. 12's K_a, the nominal inertia); the mixer makes
rotor commands, held for the step; or the identified loop steps (reduced model). Then, for
the tile's vehicles together (full model), the physics integrates the step and the wind
advances.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.control.cascade import CTRL_DTYPE, cascade_limits, cascade_step
from sim.dynamics.aero import gust_decay, wind_step
from sim.dynamics.integrate import (
    GUST_W,
    LANES,
    ROTOR_CMD,
    TILE_ROWS,
    WIND_W,
    load_constants,
    step_tile,
)
from sim.dynamics.motors import mix
from sim.dynamics.rigid_body import NX, POS
from sim.estimator import EST_DTYPE, estimator_update
from sim.jit import Record, inline_kernel, kernel
from sim.noise import NOISE_DTYPE, draw
from sim.reduced import reduced_step
from sim.sensors.baro import baro_sample
from sim.sensors.delay import history_push
from sim.sensors.gps import gps_sample
from sim.sensors.imu import imu_sample
from sim.sensors.mag import field_W, mag_sample
from sim.sensors.readings import SENSOR_DTYPE

STATE_DTYPE = np.dtype(
    [("sensors", SENSOR_DTYPE), ("est", EST_DTYPE), ("ctrl", CTRL_DTYPE), ("noise", NOISE_DTYPE)],
    align=True,
)
"""A vehicle's onboard state: `StepArrays.state`'s record."""


class StepArrays(NamedTuple):
    """Every array the 1 kHz kernel reads or writes, one row per vehicle (a `SimVehicle`
    has one row, a `VehicleBatch` one per vehicle), but `x`, one row per tile. The one
    declaration of the kernel's state: the vehicle and the batch build it by these names,
    the kernel reads it by them. Records are structured arrays of shape (N,), the rest
    float64 arrays of shape (N, ...)."""

    x: np.ndarray
    """The full model's true state and the physics' inputs, a tile of `LANES` vehicles per
    row (`sim.dynamics.integrate`'s layout), (tiles, TILE_ROWS * LANES)."""
    state: np.ndarray
    """The onboard state, a record of records (`STATE_DTYPE`; one array, not four: a call
    unboxes each array it is given, about 30 ns apiece): `sensors` (their readings and
    internal state, `sim.sensors.readings`), `est` (the onboard estimate, `sim.estimator`),
    `ctrl` (the cascade's state and outputs, and the land detector, `sim.control.cascade`)
    and `noise` (the noise streams' generators and rows, `sim.noise`)."""
    setpoint: np.ndarray
    """What the cascade is asked to do (`sim.setpoint`; an array of its own, contiguous, for
    `sim.vehicle.SimVehicle.set_setpoint`'s copy of its bytes)."""
    rstate: np.ndarray
    """The reduced model's state (`sim.reduced`'s layout)."""
    rdelay: np.ndarray
    """The reduced model's speed delay line, (N, DELAY_LEN, 2)."""
    params: np.ndarray
    """The parameters, a record of records (one array, not six: a call unboxes each array
    it is given, about 30 ns apiece): `vehicle` (the airframe, `sim.params.VehicleParams`),
    `sensors` (their rates, latencies and noise, `sim.params.SensorParams`), `environment`
    (gravity, air and wind, `sim.params.EnvironmentParams`), `controller` (the cascade's
    gains and limits, `sim.gains.ControllerGains`), `estimator` (`sim.gains.EstimatorGains`)
    and `reduced` (the identified model's constants, `sim.reduced.ReducedParams`)."""


@kernel
def period_steps(rate_hz: float, dt: float) -> int:
    """A sensor's sample period in control steps (at least one)."""
    return max(1, int(round(1.0 / (rate_hz * dt))))


@kernel
def sensor_periods(snp: Record, dt: float) -> tuple[int, int, int]:
    """The barometer's, the magnetometer's and the GPS's sample periods in control steps.
    Taken once per call of the 1 kHz loop, not at every step (three divisions)."""
    return (
        period_steps(snp.baro_rate, dt),
        period_steps(snp.mag_rate, dt),
        period_steps(snp.gps_rate, dt),
    )


@inline_kernel
def sample_sensors(
    k: int,
    x: np.ndarray,
    s: Record,
    snp: Record,
    env: Record,
    dt: float,
    every: tuple[int, int, int],
    field: tuple[float, float, float],
    n_imu: np.ndarray,
    n_baro: np.ndarray,
    n_mag: np.ndarray,
    n_gps: np.ndarray,
) -> None:
    """Take the samples due at step `k` (noise rows for this step; `every` the
    `sensor_periods`, `field` the world's magnetic field)."""
    imu_sample(s, x, snp, env, n_imu)
    if k % every[0] == 0:
        baro_sample(s, snp, every[0] * dt, int(round(snp.baro_latency / dt)), n_baro)
    if k % every[1] == 0:
        mag_sample(s, x, snp, field, n_mag)
    if k % every[2] == 0:
        gps_sample(s, snp, every[2] * dt, int(round(snp.gps_latency / dt)), n_gps)


@kernel
def _control_step(
    k: int,
    x: np.ndarray,
    rotor_cmd: np.ndarray,
    s: Record,
    e: Record,
    c: Record,
    sp: Record,
    noise: Record,
    vp: Record,
    snp: Record,
    env: Record,
    cg: Record,
    lim: tuple[float, float, float],
    eg: Record,
    every: tuple[int, int, int],
    field: tuple[float, float, float],
    dt: float,
) -> None:
    """Step k of one vehicle of the full model up to its rotor commands: its sensors (with
    their noise, `every` their `sensor_periods`), estimator (`field` the world's magnetic
    field, `field_W`), cascade (`lim` its `cascade_limits`) and mixer; `x` is its rows of its
    tile, the rest its records."""
    draw(noise)
    n = noise
    sample_sensors(k, x, s, snp, env, dt, every, field, n.imu, n.baro, n.mag, n.gps)
    estimator_update(e, s, eg, env, field, dt)
    cascade_step(c, sp, e, cg, lim, vp, env.gravity, dt)
    if c.armed != 0.0:
        ka = cg.rate_effectiveness
        mix(
            c.thrust,
            ka * vp.ixx * c.u[0],
            ka * vp.iyy * c.u[1],
            ka * vp.izz * c.u[2],
            vp,
            rotor_cmd,
        )
    else:
        rotor_cmd[:] = 0.0


@kernel
def _reduced_steps(n: int, a: StepArrays, i: int, dt: float) -> None:
    """n steps of vehicle i of the reduced model: its cascade and its identified loop."""
    p, st = a.params[i], a.state[i]
    e, c, sp, cg = st.est, st.ctrl, a.setpoint[i], p.controller
    vp, rp = p.vehicle, p.reduced
    g = p.environment.gravity
    mass = vp.mass + vp.payload_mass
    rstate, rdelay = a.rstate[i], a.rdelay[i]
    lim = cascade_limits(cg)
    for _ in range(n):
        cascade_step(c, sp, e, cg, lim, vp, g, dt)
        reduced_step(rstate, rdelay, c.u, c.thrust, c.armed != 0.0, rp, mass, g, dt, e)


@kernel
def _load(x: np.ndarray, X: np.ndarray, lane: int, first: int, rows: int) -> None:
    """Rows `first` to `first + rows` of lane `lane` of tile `X` into `x`."""
    for f in range(first, first + rows):
        x[f] = X[f * LANES + lane]


@kernel
def _store(x: np.ndarray, X: np.ndarray, lane: int, first: int, rows: int) -> None:
    """Rows `first` to `first + rows` of `x` back into lane `lane` of tile `X`."""
    for f in range(first, first + rows):
        X[f * LANES + lane] = x[f]


@kernel
def run_steps(
    n: int,
    k0: int,
    dt: float,
    reduced: bool,
    arrays: tuple[np.ndarray, ...],
    tile: int,
) -> int:
    """Advance the vehicles of tile `tile` (vehicles tile * LANES on, their rows of every
    array) by `n` control steps from step index `k0`; returns the next step index.

    `arrays` is a `StepArrays` as a plain tuple: numba dispatches on a plain tuple in half
    the time it takes on a named one, and a single vehicle at 50 Hz pays that at every
    call."""
    a = StepArrays(*arrays)
    first = tile * LANES
    count = min(LANES, a.state.shape[0] - first)
    if reduced:  # no physics to share: each vehicle on its own
        for lane in range(count):
            _reduced_steps(n, a, first + lane, dt)
        return k0 + n
    # One vehicle's rows at a time in a scratch array made once: a view made in the loop
    # costs a reference count, more than copying the rows in and out.
    X, state, setpoint, params = a.x[tile], a.state, a.setpoint, a.params
    x = np.empty(TILE_ROWS)
    rotor_cmd, wind = x[ROTOR_CMD : ROTOR_CMD + 4], x[WIND_W : WIND_W + 3]
    gust = x[GUST_W : GUST_W + 3]
    # what each vehicle takes from its parameters by divisions and transcendental functions,
    # once a call
    limits, decays = np.empty((count, 3)), np.empty((count, 2))
    periods, fields = np.empty((count, 3), np.int64), np.empty((count, 3))
    for lane in range(count):
        p = params[first + lane]
        load_constants(X, lane, p.vehicle, p.environment, dt)
        limits[lane, 0], limits[lane, 1], limits[lane, 2] = cascade_limits(p.controller)
        decays[lane, 0], decays[lane, 1] = gust_decay(p.environment, dt)
        periods[lane, 0], periods[lane, 1], periods[lane, 2] = sensor_periods(p.sensors, dt)
        fields[lane, 0], fields[lane, 1], fields[lane, 2] = field_W(p.environment)
    for j in range(n):
        k = k0 + j
        for lane in range(count):
            _load(x, X, lane, 0, NX)
            i = first + lane
            p, st = params[i], state[i]
            _control_step(
                k,
                x,
                rotor_cmd,
                st.sensors,
                st.est,
                st.ctrl,
                setpoint[i],
                st.noise,
                p.vehicle,
                p.sensors,
                p.environment,
                p.controller,
                (limits[lane, 0], limits[lane, 1], limits[lane, 2]),
                p.estimator,
                (periods[lane, 0], periods[lane, 1], periods[lane, 2]),
                (fields[lane, 0], fields[lane, 1], fields[lane, 2]),
                dt,
            )
            _store(x, X, lane, ROTOR_CMD, 4)
        step_tile(X, count, dt)
        for lane in range(count):
            i = first + lane
            _load(x, X, lane, POS, 6)  # for the history
            _load(x, X, lane, WIND_W, 6)  # and the wind's rows
            env, st = params[i].environment, state[i]
            wind_step(gust, env, st.noise.wind, (decays[lane, 0], decays[lane, 1]), wind)
            history_push(st.sensors, x)
            _store(x, X, lane, WIND_W, 6)
    return k0 + n
