"""The physics' integration against a tight reference solution of the same model.

The reference: the full model's ODE (the rigid body and the motors' first-order lag) solved
by scipy's DOP853 at rtol 1e-10, atol 1e-12, over every 1 ms control step of a flight with
the rotor commands the cascade held over that step. The simulator (the motors solved
exactly, one RK4 step for the rigid body) and the method it replaced (four RK4 sub-steps of
the whole ODE per step, the quaternion normalized after each) integrate the same commands
from the same start; each one's error is its largest distance from the reference over the
flight, in position and in attitude.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim.dynamics.rigid_body import IMPACT, ON_GROUND, POS, QUAT, ROTOR, airframe, derivative
from sim.params import SimParams
from sim.setpoint import attitude_setpoint, local_setpoint
from sim.vehicle import DT, SimVehicle
from tests.sim.conftest import hover_speed, physics, state, step

ODE = ROTOR + 4
"""The ODE's state: the rigid body, then the four rotor speeds."""


@numba.njit
def ode(y: np.ndarray, cmd: np.ndarray, p, motor_tau: float) -> np.ndarray:
    """dy/dt of the full model, the wind still."""
    body = derivative(
        (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12]),
        (y[13], y[14], y[15], y[16]),
        (y[13] * y[13], y[14] * y[14], y[15] * y[15], y[16] * y[16]),
        (0.0, 0.0, 0.0),
        p,
    )
    out = np.empty(ODE)
    for i in range(ROTOR):
        out[i] = body[i]
    for i in range(4):
        out[ROTOR + i] = (cmd[i] - y[ROTOR + i]) / motor_tau
    return out


def manoeuvre(t: float) -> np.ndarray:
    """10 s of climbs, steps, turns and a saturated climb: the kind of flight the tests make."""
    if t < 2.0:
        return local_setpoint(pos=(0, 0, 3.0), yaw=0.0)
    if t < 4.5:
        return local_setpoint(pos=(2.0, -1.0, 4.0), yaw=0.8)
    if t < 5.0:  # full thrust, tilted: the rotors at their limit
        return attitude_setpoint((math.cos(0.15), math.sin(0.15), 0.0, 0.0), 1.0)
    return local_setpoint(pos=(-1.0, 1.0, 3.0), vel=(0.0, 0.0, 0.0), yaw=-0.5)


def flown(params: SimParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start state, the rotor commands of every step, the state after every step) of 10 s
    of `manoeuvre` flown by the simulator, its setpoints at 50 Hz."""
    v = SimVehicle(params, seed=1, position=(0, 0, 2.0), airborne=True)
    start = v.x.copy()
    cmds, states = [], []
    for k in range(10_000):
        if k % 20 == 0:
            v.set_setpoint(manoeuvre(k * DT))
        v.step(1)
        cmds.append(v.rotor_cmd.copy())
        states.append(v.x.copy())
    return start, np.array(cmds), np.array(states)


def reference(y: np.ndarray, cmds: np.ndarray, p, tau: float) -> np.ndarray:
    """The ODE's state after every step, by DOP853."""
    out = []
    for cmd in cmds:
        y = solve_ivp(
            lambda t, y, c=cmd: ode(y, c, p, tau), (0.0, DT), y, "DOP853", rtol=1e-10, atol=1e-12
        ).y[:, -1]
        out.append(y)
    return np.array(out)


def four_rk4_substeps(y: np.ndarray, cmds: np.ndarray, p, tau: float) -> np.ndarray:
    """The ODE's state after every step by the method the simulator used before."""
    h = DT / 4
    out = []
    for cmd in cmds:
        for _ in range(4):
            k1 = ode(y, cmd, p, tau)
            k2 = ode(y + 0.5 * h * k1, cmd, p, tau)
            k3 = ode(y + 0.5 * h * k2, cmd, p, tau)
            k4 = ode(y + h * k3, cmd, p, tau)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            y[QUAT : QUAT + 4] /= np.linalg.norm(y[QUAT : QUAT + 4])
        out.append(y)
    return np.array(out)


def errors(states: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Largest position error [m] and attitude error [rad] of `states` against `ref`."""
    position = np.linalg.norm(states[:, POS : POS + 3] - ref[:, POS : POS + 3], axis=1).max()
    q, r = states[:, QUAT : QUAT + 4], ref[:, QUAT : QUAT + 4]
    r = r / np.linalg.norm(r, axis=1)[:, None]
    # the angle of the rotation between the two: 2 acos(|q . r|), by its stabler asin form
    dot = np.abs(np.sum(q * r, axis=1))
    attitude = 2 * np.arcsin(np.sqrt(np.clip(1 - dot * dot, 0, 1))).max()
    return float(position), float(attitude)


def test_a_10_s_flight_is_as_accurate_as_with_four_rk4_substeps(quiet):
    start, cmds, simulated = flown(quiet)
    vp, env = physics(quiet)
    p, tau = airframe(vp, env), vp.motor_tau
    assert not simulated[:, ON_GROUND].any()
    travel = np.abs(simulated[:, POS : POS + 3] - start[POS : POS + 3]).max()
    assert travel > 1.0  # it did manoeuvre
    saturated = (cmds >= vp.rotor_speed_max * (1 - 1e-12)).any(axis=1).sum()
    assert saturated > 100  # and for a tenth of a second and more, at the rotors' limit
    ref = reference(start[:ODE], cmds, p, tau)
    new = errors(simulated, ref)
    old = errors(four_rk4_substeps(start[:ODE], cmds, p, tau), ref)
    print(f"error against DOP853, position [m] and attitude [rad]: {new} (before: {old})")
    assert new[0] <= max(old[0], 1e-3)
    assert new[1] <= max(old[1], 1e-4)


def test_the_rotors_follow_their_commands_exactly_and_stay_within_their_limits():
    vp, env = physics()
    w = hover_speed(vp, env)
    x = state(pos=(0, 0, 10.0), rotor=w)
    cmd = np.full(4, vp.rotor_speed_max)  # full thrust
    for k in range(1, 30):
        step(x, cmd, vp, env, DT)
        exact = vp.rotor_speed_max + (w - vp.rotor_speed_max) * math.exp(-k * DT / vp.motor_tau)
        np.testing.assert_allclose(x[ROTOR : ROTOR + 4], exact, rtol=1e-13)
    assert x[ROTOR : ROTOR + 4].max() <= vp.rotor_speed_max
    idle = np.full(4, vp.rotor_speed_idle)
    for _ in range(30):
        step(x, idle, vp, env, DT)
    assert x[ROTOR : ROTOR + 4].min() >= vp.rotor_speed_idle


@pytest.mark.parametrize("start", [0.3, 2.0])
def test_a_drop_lands_at_the_free_fall_speed_and_rests(start):
    vp, env = physics(drag_coefficient=0.0, rotor_drag=0.0)
    x = state(pos=(0.5, -0.2, start), euler=(0.2, -0.1, 0.7))
    for _ in range(round(1.0 / DT)):
        step(x, np.zeros(4), vp, env, DT)
    assert x[ON_GROUND] == 1.0 and x[POS + 2] == 0.0
    assert x[IMPACT] == pytest.approx(math.sqrt(2 * env.gravity * start), rel=1e-9)
