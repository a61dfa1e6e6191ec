"""The full model's physics alone: equilibrium, free fall, torques, drag (eqs. 8-10), ground."""

import math

import numpy as np
import pytest

from sim.dynamics.aero import drag_force_W
from sim.dynamics.motors import mix, rotor_wrench
from sim.dynamics.rigid_body import IMPACT, OMEGA, ON_GROUND, POS, QUAT, ROTOR, VEL
from sim.rotation import euler_from_quat, rot_from_euler, rot_from_quat
from tests.sim.conftest import hover_speed, physics, state, step

DT = 0.001
STILL = np.zeros(3)


def run(x, cmd, vp, env, seconds, *, wind=STILL):
    for _ in range(round(seconds / DT)):
        step(x, cmd, vp, env, DT, wind)
    return x


def test_all_zero_case_falls_at_g():
    vp, env = physics(drag_coefficient=0.0)
    x = state(pos=(0, 0, 10))
    run(x, np.zeros(4), vp, env, DT)
    assert x[VEL + 2] == pytest.approx(-env.gravity * DT, rel=1e-12)
    assert x[VEL] == 0.0 and x[VEL + 1] == 0.0


def test_hover_equilibrium_holds_to_1e_6():
    vp, env = physics()
    w = hover_speed(vp, env)
    x = state(pos=(1.0, -2.0, 3.0), euler=(0, 0, 0.7), rotor=w)
    x0 = x.copy()
    run(x, np.full(4, w), vp, env, 10.0)
    np.testing.assert_allclose(x[:ON_GROUND], x0[:ON_GROUND], atol=1e-6)


def test_free_fall_without_drag():
    vp, env = physics(drag_coefficient=0.0)
    x = state(pos=(0, 0, 100.0))
    run(x, np.zeros(4), vp, env, 2.0)
    assert x[POS + 2] == pytest.approx(100.0 - 0.5 * env.gravity * 4.0, abs=1e-9)
    assert x[VEL + 2] == pytest.approx(-env.gravity * 2.0, abs=1e-9)


def test_free_fall_reaches_the_top_area_terminal_speed():
    vp, env = physics()
    x = state(pos=(0, 0, 5000.0))
    run(x, np.zeros(4), vp, env, 60.0)
    m = vp.mass + vp.payload_mass
    v_t = math.sqrt(2 * m * env.gravity / (env.air_density * vp.drag_coefficient * vp.area_top))
    assert -x[VEL + 2] == pytest.approx(v_t, rel=1e-3)


def test_pure_yaw_torque_yaws_without_tilting():
    vp, env = physics()
    w = hover_speed(vp, env)
    d = 40.0
    # rotors 1 and 3 faster, 2 and 4 slower, same total thrust: U2 = U3 = 0, U4 > 0
    cmd = np.array(
        [w + d, math.sqrt(2 * w * w - (w + d) ** 2), w + d, math.sqrt(2 * w * w - (w + d) ** 2)]
    )
    _, U2, U3, U4 = rotor_wrench(cmd, vp)
    assert U2 == 0.0 and U3 == 0.0 and U4 > 0
    x = state(rotor=cmd)
    run(x, cmd, vp, env, 2.0)
    roll, pitch, _ = euler_from_quat(x[QUAT : QUAT + 4])
    assert abs(roll) < 1e-12 and abs(pitch) < 1e-12
    assert x[OMEGA + 2] == pytest.approx(U4 / vp.izz * 2.0, rel=1e-9)


def test_torque_free_spin_keeps_angular_momentum():
    vp, env = physics(drag_coefficient=0.0, rotor_inertia=0.0)
    x = state(pos=(0, 0, 100.0))
    x[OMEGA : OMEGA + 3] = (1.0, -2.0, 3.0)
    inertia = np.diag([vp.ixx, vp.iyy, vp.izz])

    def world_momentum():
        return rot_from_quat(x[QUAT : QUAT + 4]) @ inertia @ x[OMEGA : OMEGA + 3]

    h0 = world_momentum()
    run(x, np.zeros(4), vp, env, 2.0)
    np.testing.assert_allclose(world_momentum(), h0, atol=1e-9)


def test_drag_area_follows_eq_9():
    vp, env = physics(rotor_drag=0.0)
    rho, v = env.air_density, 3.0
    q = 0.5 * vp.drag_coefficient * rho * v * v
    level = rot_from_euler(0, 0, 0)
    fx = drag_force_W(v, 0.0, 0.0, level, 0.0, vp, rho)[0]
    assert fx == pytest.approx(-q * vp.area_side)  # side view
    fz = drag_force_W(0.0, 0.0, v, level, 0.0, vp, rho)[2]
    assert fz == pytest.approx(-q * vp.area_top)  # top view
    a = 0.3
    fx = drag_force_W(v, 0.0, 0.0, rot_from_euler(0, a, 0), 0.0, vp, rho)[0]
    assert fx == pytest.approx(-q * (vp.area_top * math.sin(a) + vp.area_side * math.cos(a)))


def test_rotor_drag_is_linear_and_in_the_rotor_plane():
    vp, env = physics(drag_coefficient=0.0)
    level = rot_from_euler(0, 0, 0)
    f = drag_force_W(2.0, 0.0, 1.0, level, 1000.0, vp, env.air_density)
    assert f[0] == pytest.approx(-vp.rotor_drag * 1000.0 * 2.0)
    assert f[2] == 0.0


def test_steady_speed_at_fixed_height_is_eq_10():
    # quadratic drag only; the tilt held, thrust carrying the weight: v is eq. 10's
    vp, env = physics(rotor_drag=0.0)
    m = vp.mass + vp.payload_mass
    alpha = 0.2
    w = math.sqrt(m * env.gravity / math.cos(alpha) / (4 * vp.k_thrust))
    x = state(euler=(0, alpha, 0), rotor=w)
    run(x, np.full(4, w), vp, env, 60.0)
    sa, ca = math.sin(alpha), math.cos(alpha)
    v_eq10 = math.sqrt(
        2
        * m
        * env.gravity
        * sa
        / (ca * env.air_density * vp.drag_coefficient * (vp.area_top * sa + vp.area_side * ca))
    )
    assert x[VEL] == pytest.approx(v_eq10, rel=1e-3)
    assert abs(x[VEL + 2]) < 1e-6


def test_resting_on_the_ground_neither_sinks_nor_moves():
    vp, env = physics()
    x = state(pos=(2.0, 1.0, 0.0), euler=(0, 0, 1.0), on_ground=True)
    x0 = x.copy()
    run(x, np.zeros(4), vp, env, 5.0)
    np.testing.assert_array_equal(x[:ROTOR], x0[:ROTOR])
    idle = np.full(4, vp.rotor_speed_idle)
    run(x, idle, vp, env, 5.0)
    np.testing.assert_array_equal(x[:ROTOR], x0[:ROTOR])
    np.testing.assert_allclose(x[ROTOR : ROTOR + 4], idle)


def test_touchdown_without_bounce():
    vp, env = physics(drag_coefficient=0.0)
    x = state(pos=(0, 0, 0.5), euler=(0.1, -0.05, 0.4))
    landed_at = None
    for k in range(2000):
        step(x, np.zeros(4), vp, env, DT)
        if x[ON_GROUND] and landed_at is None:
            landed_at = k
        if landed_at is not None:
            assert x[POS + 2] == 0.0 and x[VEL + 2] == 0.0
    assert landed_at is not None
    assert x[IMPACT] == pytest.approx(math.sqrt(2 * env.gravity * 0.5), rel=2e-3)
    roll, pitch, yaw = euler_from_quat(x[QUAT : QUAT + 4])
    assert (roll, pitch) == (0.0, 0.0) and yaw == pytest.approx(0.4)


def test_lifts_off_when_thrust_exceeds_weight():
    vp, env = physics()
    w = hover_speed(vp, env)
    x = state(pos=(0, 0, 0), on_ground=True)
    run(x, np.full(4, 0.99 * w), vp, env, 1.0)
    assert x[ON_GROUND] == 1.0 and x[POS + 2] == 0.0
    run(x, np.full(4, 1.1 * w), vp, env, 1.0)
    assert x[ON_GROUND] == 0.0 and x[POS + 2] > 0.5


def test_mixer_inverts_eq_2_within_limits():
    vp, _ = physics()
    cmd = np.zeros(4)
    m = vp.mass + vp.payload_mass
    for U1, tx, ty, tz in [(m * 9.81, 0.05, -0.03, 0.002), (8.0, -0.1, 0.02, -0.004)]:
        mix(U1, tx, ty, tz, vp, cmd)
        np.testing.assert_allclose(rotor_wrench(cmd, vp), (U1, tx, ty, tz), rtol=1e-9, atol=1e-12)


def test_mixer_keeps_attitude_over_thrust_when_saturated():
    vp, _ = physics()
    cmd = np.zeros(4)
    f_max = 4 * vp.k_thrust * vp.rotor_speed_max**2
    mix(f_max, 0.2, 0.0, 0.01, vp, cmd)  # full thrust and a large roll torque
    U1, U2, _, _ = rotor_wrench(cmd, vp)
    assert pytest.approx(0.2) == U2  # roll torque kept
    assert f_max > U1  # thrust gave way
    assert cmd.max() <= vp.rotor_speed_max + 1e-9
    assert cmd.min() >= vp.rotor_speed_idle - 1e-9
