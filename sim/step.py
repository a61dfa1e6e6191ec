"""The 1 kHz lockstep loop of one simulated vehicle: sensors -> estimator -> cascade -> plant.

`run_steps` advances a vehicle by n control steps. Every piece of state is a plain array or
numpy record passed in, and the step is a function of them, so the same kernel can later be
run over batches of vehicles. Noise comes in as pre-drawn standard normals (one row per step
per stream), drawn outside by `sim.noise` from each stream's own seeded generator, so runs
are bit-identical for a seed whatever the chunking.

Per step k (time k dt): the sensors due at k sample the true state (the IMU every step, the
others at their rates, late by their latencies); the estimator updates; the cascade computes
the rate commands u and thrust U1 from the setpoint; the low-level processor maps u to
torques K_a I u (eq. 12's K_a, the nominal inertia); the mixer makes rotor commands, held
for the step while the physics integrates (full model), or the identified loop steps
(reduced model); the wind advances.
"""

from __future__ import annotations

import numpy as np

from sim.control.cascade import cascade_update
from sim.dynamics.aero import wind_step
from sim.dynamics.integrate import step_physics
from sim.dynamics.motors import mix
from sim.estimator import estimator_update
from sim.jit import Record, kernel
from sim.reduced import reduced_step
from sim.sensors.baro import baro_sample
from sim.sensors.delay import history_push
from sim.sensors.gps import gps_sample
from sim.sensors.imu import imu_sample
from sim.sensors.mag import mag_sample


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
    x: np.ndarray,
    s_arr: np.ndarray,
    e_arr: np.ndarray,
    c_arr: np.ndarray,
    sp_arr: np.ndarray,
    vp_arr: np.ndarray,
    snp_arr: np.ndarray,
    env_arr: np.ndarray,
    cg_arr: np.ndarray,
    eg_arr: np.ndarray,
    rstate: np.ndarray,
    rdelay: np.ndarray,
    rp_arr: np.ndarray,
    gust: np.ndarray,
    wind: np.ndarray,
    rotor_cmd: np.ndarray,
    n_imu: np.ndarray,
    n_baro: np.ndarray,
    n_mag: np.ndarray,
    n_gps: np.ndarray,
    n_wind: np.ndarray,
) -> int:
    """Advance `n` control steps from step index `k0`; returns the next step index.

    Records come as one-element arrays (so the kernel writes into the caller's memory).
    """
    s, e, c, sp = s_arr[0], e_arr[0], c_arr[0], sp_arr[0]
    vp, snp, env, cg, eg, rp = vp_arr[0], snp_arr[0], env_arr[0], cg_arr[0], eg_arr[0], rp_arr[0]
    g = env.gravity
    mass = vp.mass + vp.payload_mass
    for j in range(n):
        k = k0 + j
        if not reduced:
            sample_sensors(k, x, s, snp, env, dt, n_imu[j], n_baro[j], n_mag[j], n_gps[j])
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
        wind_step(gust, env, n_wind[j], dt, wind)
        history_push(s, x)
    return k0 + n
