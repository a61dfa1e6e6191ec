"""The batched simulator steps each vehicle exactly as a single vehicle would."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

from sim.batch import VehicleBatch
from sim.params import SimParams
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def fleet(model: str = "full") -> list[SimVehicle]:
    """Three vehicles with their own seed, mass, gains and wind, one resting on the ground."""
    base = SimParams()
    heavy = base.replace(vehicle=dataclasses.replace(base.vehicle, payload_mass=0.15))
    calm = base.replace(environment=dataclasses.replace(base.environment, wind=False))
    soft = base.replace(controller=dataclasses.replace(base.controller, vel_p=0.3))
    return [
        SimVehicle(heavy, seed=3, model=model, position=(0, 0, 3.0), airborne=True),
        SimVehicle(calm, seed=4, model=model, position=(1, 2, 2.0), airborne=True, yaw=0.5),
        SimVehicle(soft, seed=5, model=model),
    ]


def setpoint(t: float) -> np.ndarray:
    return local_setpoint(pos=(np.sin(0.3 * t), 1.0, 2.5), vel=(0.3 * np.cos(0.3 * t), 0, 0))


@pytest.mark.parametrize("model", ["full", "reduced"])
def test_a_batch_equals_its_vehicles_run_one_by_one(model: str):
    singles = fleet(model)
    batch = VehicleBatch(fleet(model))
    singles[2].arm()
    batch.ctrl[2]["armed"] = 1.0
    # chunks of 20 steps (50 Hz setpoints) that straddle the noise blocks' ends, and odd ones
    chunks = [20] * 60 + [7, 1, 1013, 20, 1500]
    for n in chunks:
        sp = setpoint(batch.time)
        for v in singles:
            v.set_setpoint(sp)
            v.step(n)
        batch.set_setpoint(sp)
        batch.step(n)
    assert batch.step_index == singles[0].step_index == sum(chunks)
    for i, v in enumerate(singles):
        assert np.array_equal(batch.x[i], v.x), f"vehicle {i}: state differs"
        assert batch.est[i].tobytes() == v.est.tobytes(), f"vehicle {i}: estimate differs"
        assert batch.ctrl[i].tobytes() == v.ctrl.tobytes(), f"vehicle {i}: controller differs"
    # and the vehicles did differ from each other (the test is not comparing three copies)
    assert not np.array_equal(batch.x[0], batch.x[1])
    assert batch.est[2]["pos"][2] > 1.0, "the vehicle on the ground took off"


def test_one_setpoint_per_vehicle():
    batch = VehicleBatch(fleet()[:2])
    targets = np.concatenate(
        [local_setpoint(pos=(0, 0, 3.5)), local_setpoint(pos=(2, 1, 2.0), yaw=0.5)]
    )
    batch.set_setpoint(targets)
    batch.step(15000)
    np.testing.assert_allclose(batch.est["pos"], [[0, 0, 3.5], [2, 1, 2.0]], atol=0.3)


def test_a_batch_refuses_mixed_models_and_used_vehicles():
    used = SimVehicle(position=(0, 0, 3.0), airborne=True)
    used.step(5)
    with pytest.raises(ValueError, match="share a model"):
        VehicleBatch([SimVehicle(), SimVehicle(model="reduced")])
    with pytest.raises(ValueError, match="are new"):
        VehicleBatch([used])
    with pytest.raises(ValueError, match="at least one"):
        VehicleBatch([])


@pytest.mark.skipif(
    numba.config.NUMBA_NUM_THREADS < 2, reason="one core: two threads cannot be compared"
)
def test_the_threads_do_not_change_the_result():
    def run(threads: int) -> np.ndarray:
        batch = VehicleBatch(fleet()[:2] + fleet()[:2], threads=threads)
        batch.set_setpoint(local_setpoint(pos=(1.0, 1.0, 3.0)))
        for _ in range(50):
            batch.step(20)
        return batch.x.copy()

    one, two = run(1), run(2)
    assert np.array_equal(one, two)
    assert not np.array_equal(one[0], one[1])
