"""Calibration to the paper: the simulated vehicle identifies like the real one (Tables I, II).

The unpublished parameters (rotor drag, GPS latency) are set so that these fits land
inside the paper's ranges; docs/calibration.md tells how. The experiments mimic the paper's:
a time-varying attitude at a held height, logged and fitted."""

import dataclasses

import numpy as np
import pytest

from groundstation.analysis.identification import fit_fopdt, fit_rate_subsystem
from sim.offline import fly
from sim.params import SimParams
from sim.rotation import quat_from_euler
from sim.setpoint import attitude_setpoint, local_setpoint
from sim.vehicle import SimVehicle
from tests.sim.conftest import NO_WIND

TABLE_II = {"gain": (6.13, 19.61), "tau": (0.63, 2.69), "delay": (0.47, 0.84)}
TABLE_I_GAIN = (13.05, 32.30)


def attitude_steps(params: SimParams, seed: int, amplitude: float = 0.1):
    """Pitch steps at a held 3 m (acceleration setpoints: tilt = a / g), 50 Hz log."""
    v = SimVehicle(params, seed=seed, position=(0, 0, 3.0), airborne=True)
    plan = [
        (0.0, 3),
        (amplitude, 6),
        (0.0, 6),
        (-amplitude, 6),
        (0.0, 6),
        (0.5 * amplitude, 6),
        (-0.5 * amplitude, 6),
        (0.0, 6),
    ]
    ends = np.cumsum([d for _, d in plan])

    def sp(t: float) -> np.ndarray:
        a = plan[min(int(np.searchsorted(ends, t, side="right")), len(plan) - 1)][0]
        return local_setpoint(
            pos=(np.nan, np.nan, 3.0),
            vel=(np.nan, np.nan, 0.0),
            acc=(9.81 * np.tan(a), 0.0, 0.0),
            yaw=0.0,
        )

    return fly(v, sp, float(ends[-1]), rate=50.0)


@pytest.mark.parametrize("seed", [3, 4])
def test_speed_response_fits_inside_table_ii(seed: int):
    r = attitude_steps(SimParams(environment=NO_WIND), seed)
    fit = fit_fopdt(r.t, r.est_euler[:, 1], r.est_vel[:, 0])
    for name, (lo, hi) in TABLE_II.items():
        assert lo <= getattr(fit, name) <= hi, f"{name} = {getattr(fit, name):.3f}"
    assert fit.fit_percent > 70.0


def test_the_delay_sits_between_attitude_and_measured_speed():
    # model notes: L lives in the measured speed (GPS latency, estimator), not in the
    # attitude loop; fitting the true speed instead finds no delay at all
    r = attitude_steps(SimParams(environment=NO_WIND), 3)
    true_fit = fit_fopdt(r.t, r.true_euler[:, 1], r.true_vel[:, 0])
    assert true_fit.delay < 0.05
    assert true_fit.fit_percent > 90.0


def _speed_fit(params: SimParams):
    r = attitude_steps(params, 5)
    return fit_fopdt(r.t, r.est_euler[:, 1], r.est_vel[:, 0])


def test_the_200_g_payload_slows_the_speed_response():
    # rotor drag grows with rotor speed, which grows as sqrt(mass): tau ~ sqrt(m), x1.18
    base = SimParams(environment=NO_WIND)
    heavy = base.replace(vehicle=dataclasses.replace(base.vehicle, payload_mass=0.2))
    light, loaded = _speed_fit(base), _speed_fit(heavy)
    assert loaded.tau > 1.1 * light.tau
    assert TABLE_II["tau"][0] <= loaded.tau <= TABLE_II["tau"][1]


def test_rate_subsystem_fits_inside_table_i():
    # "references and responses for the rate loop", here at the loops' own 1 kHz
    v = SimVehicle(SimParams(environment=NO_WIND), seed=2, position=(0, 0, 3.0), airborne=True)
    hover = v.params.vehicle.total_mass * 9.81 / v.thrust_max
    rng = np.random.default_rng(0)
    t, rate_sp, rate = [], [], []
    for _ in range(40):
        v.set_setpoint(attitude_setpoint(quat_from_euler(rng.uniform(-0.05, 0.05), 0, 0), hover))
        for _ in range(250):
            v.step(1)
            t.append(v.time)
            rate_sp.append(v.controller["rate_sp"][0])
            rate.append(v.estimate["omega"][0])
    fit = fit_rate_subsystem(
        np.array(t), np.array(rate_sp), np.array(rate), v.params.controller.rate_p
    )
    assert TABLE_I_GAIN[0] <= fit.gain <= TABLE_I_GAIN[1]
    assert fit.tau < 0.002  # Table I: 0.001 s in every experiment
    assert fit.fit_percent > 90.0
