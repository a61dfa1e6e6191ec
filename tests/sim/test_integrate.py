"""Fixed-step integration: convergence of the closed-loop flight in the physics step."""

import numpy as np

from sim.offline import fly
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def manoeuvre(t: float) -> np.ndarray:
    """10 s of climbs, steps and a turn, the kind of flight the tests make."""
    if t < 3.0:
        return local_setpoint(pos=(0, 0, 3.0), yaw=0.0)
    if t < 6.0:
        return local_setpoint(pos=(2.0, -1.0, 4.0), yaw=0.8)
    return local_setpoint(pos=(-1.0, 1.0, 3.0), vel=(0.0, 0.0, 0.0), yaw=-0.5)


def flight(quiet, substeps: int):
    v = SimVehicle(quiet, seed=1, position=(0, 0, 2.0), airborne=True, substeps=substeps)
    return fly(v, manoeuvre, 10.0)


def test_halving_the_physics_step_changes_a_10_s_flight_by_far_less_than_1_mm(quiet):
    coarse, fine, finer = flight(quiet, 4), flight(quiet, 8), flight(quiet, 16)
    moved = np.abs(coarse.true_pos - coarse.true_pos[0]).max()
    assert moved > 1.0  # it did manoeuvre
    d1 = np.abs(coarse.true_pos - fine.true_pos).max()
    d2 = np.abs(fine.true_pos - finer.true_pos).max()
    assert d1 < 1e-3
    assert d2 < d1  # and it converges
