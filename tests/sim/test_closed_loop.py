"""The whole vehicle in closed loop on the full model: take-off, hover and ramp, an altitude
step, the rectangle and the circle in wind within the paper's bounds, a kill and a landing;
determinism, and the reduced model as an option.

Tracking figures are taken on the vehicle's own estimate, as the paper's were (its Figs. 6-11
plot logged GPS and pressure height); the truth is checked too, with the GPS's slow wander
and latency in it (see docs/calibration.md for why the truth leads the estimate)."""

import math

import numpy as np
import pytest

from sim.offline import fly
from sim.params import SimParams
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle


def smooth_step(t: float, duration: float) -> tuple[float, float]:
    """(s, ds/dt) of a cosine blend from 0 to 1 over `duration` seconds."""
    if t <= 0.0:
        return 0.0, 0.0
    if t >= duration:
        return 1.0, 0.0
    return 0.5 * (1 - math.cos(math.pi * t / duration)), 0.5 * math.pi / duration * math.sin(
        math.pi * t / duration
    )


def takeoff_then(v: SimVehicle, height: float = 3.0) -> None:
    """Arm on the ground and climb to `height` at up to 0.5 m/s, then settle 5 s."""
    v.arm()
    climb = 2.0 * height / 0.5 / math.pi * math.pi / 2  # peak speed 0.5 m/s

    def up(t: float) -> np.ndarray:
        s, ds = smooth_step(t, climb)
        return local_setpoint(pos=(0, 0, height * s), vel=(0, 0, height * ds), yaw=0.0)

    fly(v, up, climb + 5.0)


def test_take_off_hover_and_ramp(no_wind: SimParams):
    # GIVEN a vehicle resting on the ground, noisy sensors, still air
    v = SimVehicle(no_wind, seed=11)
    assert v.landed and not v.armed
    # WHEN it takes off to 3 m, hovers, and follows a 10 m ramp at 1 m/s (Fig. 7)
    takeoff_then(v)
    assert not v.landed
    t0 = v.time + 10.0

    def ramp(t: float) -> np.ndarray:
        x = min(10.0, max(0.0, t - t0))
        return local_setpoint(
            pos=(x, 0, 3.0), vel=(1.0 if t0 <= t < t0 + 10 else 0.0, 0, 0), yaw=0.0
        )

    r = fly(v, ramp, 45.0)
    # THEN the hover holds 3 m, and the ramp overshoots < 15 % with a steady error < 0.1 m
    hover = r.after(t0 - 8.0, t0)
    assert np.abs(r.est_pos[hover, 2] - 3.0).max() < 0.1
    overshoot = (r.est_pos[:, 0].max() - 10.0) / 10.0 * 100.0
    assert overshoot < 15.0
    end = r.after(r.t[-1] - 5.0)
    steady = np.linalg.norm(r.est_pos[end].mean(axis=0) - [10.0, 0.0, 3.0])
    assert steady < 0.1
    true_steady = np.linalg.norm(r.true_pos[end].mean(axis=0) - [10.0, 0.0, 3.0])
    assert true_steady < 0.3  # the GPS's slow wander is invisible to the vehicle
    assert (r.true_pos[:, 0].max() - 10.0) / 10.0 * 100.0 < 15.0


def test_altitude_step_of_2_m(no_wind: SimParams):
    v = SimVehicle(no_wind, seed=12, position=(0, 0, 3.0), airborne=True)
    fly(v, lambda t: local_setpoint(pos=(0, 0, 3.0), yaw=0.0), 5.0)
    r = fly(v, lambda t: local_setpoint(pos=(0, 0, 5.0), yaw=0.0), 20.0)
    end = r.after(r.t[-1] - 5.0)
    assert abs(r.est_pos[end, 2].mean() - 5.0) < 0.1
    assert abs(r.true_pos[end, 2].mean() - 5.0) < 0.1
    rise = r.t[np.argmax(r.est_pos[:, 2] > 4.9)] - r.t[0]
    assert rise < 7.0  # the paper: delay within 7 s
    assert r.est_pos[:, 2].max() < 5.0 + 0.1 * 2.0


def rectangle(width: float, length: float, height: float, side_time: float):
    """Setpoint function: a rectangle from (0, 0), stopping smoothly at each corner."""
    corners = [(0.0, 0.0), (length, 0.0), (length, width), (0.0, width)]

    def sp(t: float) -> np.ndarray:
        k = int(t // side_time)
        a, b = np.array(corners[k % 4]), np.array(corners[(k + 1) % 4])
        s, ds = smooth_step(t - k * side_time, side_time)
        p, vel = a + (b - a) * s, (b - a) * ds
        return local_setpoint(pos=(p[0], p[1], height), vel=(vel[0], vel[1], 0.0), yaw=0.0)

    return sp


def circle(radius: float, speed: float, height: float, spin_up: float = 5.0):
    """Setpoint function: a circle through (0, 0), centre (-radius, 0), speed ramped up."""
    w = speed / radius

    def angle(t: float) -> tuple[float, float]:
        if t < spin_up:  # angular speed grows linearly over `spin_up` seconds
            return 0.5 * w * t * t / spin_up, w * t / spin_up
        return w * (t - 0.5 * spin_up), w

    def sp(t: float) -> np.ndarray:
        a, da = angle(t)
        return local_setpoint(
            pos=(radius * math.cos(a) - radius, radius * math.sin(a), height),
            vel=(-radius * da * math.sin(a), radius * da * math.cos(a), 0.0),
            yaw=0.0,
        )

    return sp


def horizontal_error(r, sp_fn, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance from the reference in use (est, true) for every sample."""
    ref = np.array([sp_fn(t - 0.02 - t0)[0]["pos"] for t in r.t])
    return (
        np.linalg.norm(r.est_pos[:, :2] - ref[:, :2], axis=1),
        np.linalg.norm(r.true_pos[:, :2] - ref[:, :2], axis=1),
    )


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["rectangle", "circle"])
def test_140_s_rectangle_and_circle_within_half_a_metre_in_wind(shape: str):
    # GIVEN the default vehicle: wind with gusts, GPS noise and wander, noisy IMU and baro
    v = SimVehicle(
        SimParams(), seed=21 if shape == "rectangle" else 22, position=(0, 0, 3.0), airborne=True
    )
    sp_fn = rectangle(4.0, 6.0, 3.0, 17.5) if shape == "rectangle" else circle(3.0, 0.65, 3.0)
    fly(v, lambda t: sp_fn(0.0), 10.0)
    t0 = v.time
    # WHEN it flies 140 s from position setpoints (with velocity feed-forward) at 50 Hz
    r = fly(v, lambda t: sp_fn(t - t0), 140.0, rate=50.0)
    est, true = horizontal_error(r, sp_fn, t0)
    # THEN its trajectory error stays within the paper's 0.5 m
    assert est.max() < 0.5, f"max {est.max():.3f} m"
    assert np.abs(r.est_pos[:, 2] - 3.0).max() < 0.5
    # the truth carries the GPS latency's lead and its wander (docs/calibration.md)
    assert true.mean() < 0.6


def test_a_seed_gives_bit_identical_runs_whatever_the_chunking():
    def run(chunks):
        v = SimVehicle(SimParams(), seed=5, position=(0, 0, 3.0), airborne=True)
        v.set_setpoint(local_setpoint(pos=(1.0, 2.0, 3.5), yaw=0.3))
        for n in chunks:
            v.step(n)
        return v.x.copy(), v.est.copy()

    a = run([2000])
    b = run([1] * 7 + [13, 980, 1000])
    assert np.array_equal(a[0], b[0]) and a[1].tobytes() == b[1].tobytes()
    c = run([20] * 100)
    assert np.array_equal(a[0], c[0])


def test_different_seeds_give_different_runs():
    def final(seed):
        v = SimVehicle(SimParams(), seed=seed, position=(0, 0, 3.0), airborne=True)
        v.set_setpoint(local_setpoint(pos=(0, 0, 3.0), yaw=0.0))
        v.step(3000)
        return v.x.copy()

    assert not np.array_equal(final(1), final(2))
    assert np.array_equal(final(3), final(3))


def test_the_reduced_model_is_one_option_away():
    v = SimVehicle(model="reduced", position=(0, 0, 3.0), airborne=True)
    r = fly(v, lambda t: local_setpoint(pos=(2.0, -1.0, 3.5), yaw=0.0), 30.0)
    np.testing.assert_allclose(r.est_pos[-1], [2.0, -1.0, 3.5], atol=0.05)


def test_disarm_in_flight_is_a_kill():
    v = SimVehicle(SimParams(), seed=3, position=(0, 0, 3.0), airborne=True)
    v.set_setpoint(local_setpoint(pos=(0, 0, 3.0), yaw=0.0))
    v.step(1000)
    v.disarm()
    v.step(2000)
    tr = v.truth()
    assert tr.on_ground and np.all(tr.rotor_speed < 1.0)


@pytest.mark.parametrize("seed", [31, 32, 33, 34])
def test_landing_in_wind_touches_down_once_and_is_detected(seed: int):
    # GIVEN a hover at 3 m in the default (gusty) wind
    v = SimVehicle(SimParams(), seed=seed, position=(0, 0, 3.0), airborne=True)
    fly(v, lambda t: local_setpoint(pos=(0, 0, 3.0), yaw=0.0), 10.0)
    # WHEN it descends at 0.5 m/s holding x-y, as AUTO.LAND does
    r = fly(
        v, lambda t: local_setpoint(pos=(0.0, 0.0, math.nan), vel=(0.0, 0.0, -0.5), yaw=0.0), 15.0
    )
    # THEN the land detector fires soon after touchdown and the vehicle stays put
    touchdown = r.t[np.argmax(r.true_pos[:, 2] <= 0.0)]
    landed_at = r.t[np.argmax(r.landed)]
    assert r.landed[-1]
    assert landed_at - touchdown < 1.5
    after = r.after(landed_at)
    assert np.ptp(r.true_pos[after, 0]) < 1e-9 and np.all(r.true_pos[after, 2] == 0.0)
