"""The 1 kHz lockstep loop of the simulated vehicle: sensors -> estimator -> cascade -> plant.

`run_steps` advances one vehicle by n control steps: row i of every array of a `StepArrays`,
the one declaration of what the step reads and writes. A `SimVehicle` is row 0 of its own
arrays; a `VehicleBatch` runs the same kernel on each of its rows (`sim.batch.run_batch`,
which takes the same arguments but the row). Noise comes in as pre-drawn standard normals
(`sim.noise.NoiseRows`, one row per step per stream), drawn outside from each stream's own
seeded generator, so runs are bit-identical for a seed whatever the chunking.

Per step k (time k dt): the sensors due at k sample the true state (the IMU every step, the
others at their rates, late by their latencies); the estimator updates; the cascade computes
the rate commands u and thrust U1 from the setpoint; the low-level processor maps u to
torques K_a I u (eq. 12's K_a, the nominal inertia); the mixer makes rotor commands, held
for the step while the physics integrates (full model), or the identified loop steps
(reduced model); the wind advances.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.control.cascade import cascade_update
from sim.dynamics.aero import wind_step
from sim.dynamics.integrate import step_physics
from sim.dynamics.motors import mix
from sim.estimator import estimator_update
from sim.jit import Record, kernel
from sim.noise import NoiseRows
from sim.reduced import reduced_step
from sim.sensors.baro import baro_sample
from sim.sensors.delay import history_push
from sim.sensors.gps import gps_sample
from sim.sensors.imu import imu_sample
from sim.sensors.mag import mag_sample


class StepArrays(NamedTuple):
    """Every array the 1 kHz kernel reads or writes, one row per vehicle (a `SimVehicle`
    has one row, a `VehicleBatch` one per vehicle). The one declaration of the kernel's
    state: the vehicle and the batch build it by these names, the kernel reads it by them.
    Records are structured arrays of shape (N,), the rest float64 arrays of shape (N, ...)."""

    x: np.ndarray
    """The full model's true state (`sim.dynamics.rigid_body`'s layout)."""
    sensors: np.ndarray
    """The sensors' readings and internal state (`sim.sensors.readings`)."""
    est: np.ndarray
    """The onboard estimate (`sim.estimator`)."""
    ctrl: np.ndarray
    """The cascade's state and outputs, and the land detector (`sim.control.cascade`)."""
    setpoint: np.ndarray
    """What the cascade is asked to do (`sim.setpoint`)."""
    rstate: np.ndarray
    """The reduced model's state (`sim.reduced`'s layout)."""
    rdelay: np.ndarray
    """The reduced model's speed delay line, (N, DELAY_LEN, 2)."""
    gust: np.ndarray
    """The wind's gust filter state, (N, 3)."""
    wind: np.ndarray
    """The wind now [m/s, world ENU], (N, 3)."""
    rotor_cmd: np.ndarray
    """The mixer's rotor speed commands held over the step [rad/s], (N, 4)."""
    vehicle_params: np.ndarray
    """The airframe (`sim.params.VehicleParams`' record)."""
    sensor_params: np.ndarray
    """The sensors' rates, latencies and noise (`sim.params.SensorParams`' record)."""
    environment: np.ndarray
    """Gravity, air and wind (`sim.params.EnvironmentParams`' record)."""
    controller_gains: np.ndarray
    """The cascade's gains and limits (`sim.gains.ControllerGains`' record)."""
    estimator_gains: np.ndarray
    """The estimator's gains (`sim.gains.EstimatorGains`' record)."""
    reduced_params: np.ndarray
    """The identified model's constants (`sim.reduced.ReducedParams`' record)."""


@kernel
def period_steps(rate_hz: float, dt: float) -> int:
    """A sensor's sample period in control steps (at least one)."""
    return max(1, int(round(1.0 / (rate_hz * dt))))


@kernel
def sample_sensors(
    k: int,
    x: np.ndarray,
    s: Record,
    snp: Record,
    env: Record,
    dt: float,
    n_imu: np.ndarray,
    n_baro: np.ndarray,
    n_mag: np.ndarray,
    n_gps: np.ndarray,
) -> None:
    """Take the samples due at step `k` (noise rows for this step)."""
    imu_sample(s, x, snp, env, n_imu)
    baro_every = period_steps(snp.baro_rate, dt)
    if k % baro_every == 0:
        baro_sample(s, snp, baro_every * dt, int(round(snp.baro_latency / dt)), n_baro)
    if k % period_steps(snp.mag_rate, dt) == 0:
        mag_sample(s, x, snp, env, n_mag)
    gps_every = period_steps(snp.gps_rate, dt)
    if k % gps_every == 0:
        gps_sample(s, snp, gps_every * dt, int(round(snp.gps_latency / dt)), n_gps)


@kernel
def run_steps(
    n: int,
    k0: int,
    dt: float,
    substeps: int,
    reduced: bool,
    arrays: tuple[np.ndarray, ...],
    noise: tuple[np.ndarray, ...],
    at: int,
    i: int,
) -> int:
    """Advance vehicle `i` (row i of every array) by `n` control steps from step index `k0`,
    with the noise rows from `at` on; returns the next step index.

    `arrays` is a `StepArrays`, `noise` a `NoiseRows`, each as a plain tuple: numba
    dispatches on a plain tuple in half the time it takes on a named one, and a single
    vehicle at 50 Hz pays that at every call."""
    a, z = StepArrays(*arrays), NoiseRows(*noise)
    x, s, e, c, sp = a.x[i], a.sensors[i], a.est[i], a.ctrl[i], a.setpoint[i]
    vp, snp, env = a.vehicle_params[i], a.sensor_params[i], a.environment[i]
    cg, eg, rp = a.controller_gains[i], a.estimator_gains[i], a.reduced_params[i]
    rstate, rdelay, gust, wind = a.rstate[i], a.rdelay[i], a.gust[i], a.wind[i]
    rotor_cmd = a.rotor_cmd[i]
    g = env.gravity
    mass = vp.mass + vp.payload_mass
    for j in range(n):
        k = k0 + j
        row = at + j
        if not reduced:
            imu, baro, mag, gps = z.imu[i, row], z.baro[i, row], z.mag[i, row], z.gps[i, row]
            sample_sensors(k, x, s, snp, env, dt, imu, baro, mag, gps)
            estimator_update(e, s, eg, env, dt)
        cascade_update(c, sp, e, cg, vp, g, dt)
        armed = c.armed != 0.0
        if reduced:
            reduced_step(rstate, rdelay, c.u, c.thrust, armed, rp, mass, g, dt, e)
            continue
        if armed:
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
        step_physics(x, rotor_cmd, wind, vp, env, dt, substeps)
        wind_step(gust, env, z.wind[i, row], dt, wind)
        history_push(s, x)
    return k0 + n
