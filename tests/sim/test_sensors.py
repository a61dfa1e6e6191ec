"""Sensors: rates, latency, noise levels, and independent seeded streams with off switches."""

import dataclasses

import numpy as np
import pytest

from common.param_schema import to_record
from sim.noise import GPS, NOISE_DTYPE, STREAMS, NoiseStream, draw
from sim.params import SimParams
from sim.rotation import rot_from_quat
from sim.sensors.mag import field_W
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle
from tests.sim.conftest import NO_NOISE, NO_WIND


def hovering(params: SimParams, seed: int = 0) -> SimVehicle:
    v = SimVehicle(params, seed=seed, position=(0, 0, 3.0), airborne=True)
    v.set_setpoint(local_setpoint(pos=(0, 0, 3.0), yaw=0.0))
    return v


def test_exact_imu_at_rest_reads_gravity_up():
    v = SimVehicle(SimParams(sensors=NO_NOISE, environment=NO_WIND))
    v.step(10)
    s = v.sensors[0]
    np.testing.assert_allclose(s["accel"], [0, 0, 9.81], atol=1e-12)
    np.testing.assert_allclose(s["gyro"], 0, atol=1e-12)


def test_gps_runs_at_5_hz_and_baro_at_its_rate():
    v = hovering(SimParams())
    v.step(1)
    g0, b0 = v.sensors[0]["gps_seq"], v.sensors[0]["baro_seq"]
    v.step(10000)
    assert v.sensors[0]["gps_seq"] - g0 == pytest.approx(50, abs=1)
    assert v.sensors[0]["baro_seq"] - b0 == pytest.approx(500, abs=1)


def test_gps_is_late_by_its_latency():
    p = SimParams(sensors=NO_NOISE, environment=NO_WIND)
    v = SimVehicle(p, position=(0, 0, 3.0), airborne=True)
    v.set_setpoint(local_setpoint(pos=(np.nan, np.nan, 3.0), vel=(1.0, 0, 0), yaw=0.0))
    history = {}
    for _ in range(6000):
        v.step(1)
        history[v.step_index] = v.truth().pos_W[0]
    s = v.sensors[0]
    lag_steps = round(p.sensors.gps_latency * 1000)
    # the last fix was taken at the last multiple of 200 steps and shows the truth of then
    k_fix = (v.step_index - 1) // 200 * 200
    assert s["gps_pos"][0] == pytest.approx(history[k_fix - lag_steps], abs=1e-9)


def test_noise_levels_match_their_parameters():
    p = SimParams(environment=NO_WIND)
    v = hovering(p, seed=4)
    gyro, baro = [], []
    v.step(2000)
    for _ in range(4000):
        v.step(1)
        gyro.append(v.sensors[0]["gyro"][2] - v.truth().omega_B[2])
        baro.append(v.sensors[0]["baro_height"] - v.truth().pos_W[2])
    assert np.std(gyro) == pytest.approx(p.sensors.gyro_noise_std, rel=0.1)
    assert np.std(baro) < 0.3


def test_magnetometer_sees_the_field_in_the_body_frame():
    p = SimParams(sensors=NO_NOISE, environment=NO_WIND)
    v = SimVehicle(p, position=(0, 0, 3.0), yaw=0.7, airborne=True)
    v.set_setpoint(local_setpoint(pos=(0, 0, 3.0), yaw=0.7))
    v.step(100)
    R = rot_from_quat(v.truth().q_WB)
    m_W = np.array(field_W(to_record(p.environment)[0]))
    np.testing.assert_allclose(v.sensors[0]["mag"], R.T @ m_W, atol=1e-9)


def test_each_stream_is_independent_of_the_others_off_switch():
    base = SimParams(environment=NO_WIND)
    imu_off = base.replace(sensors=dataclasses.replace(base.sensors, imu_noise=False))

    def gps_noise(params):
        v = SimVehicle(params, seed=9)  # resting: truth is the origin, GPS shows its noise
        fixes = []
        for _ in range(20):
            v.step(200)
            fixes.append(v.sensors[0]["gps_pos"].copy())
        return np.array(fixes)

    a, b = gps_noise(base), gps_noise(imu_off)
    assert np.array_equal(a, b)
    assert np.std(a[:, 0]) > 0.01


def test_the_kernel_draws_numpys_normals():
    """Each stream is numpy's PCG64 with numpy's ziggurat, drawn in the kernel: the same
    numbers numpy's generator gives (200,000 draws: the ziggurat's wedges and tail too)."""
    stream, numpys = NoiseStream("gps", 3, True), NoiseStream("gps", 3, True)
    stream.initial(4)
    np.testing.assert_array_equal(numpys.initial(4), NoiseStream("gps", 3, True).initial(4))
    n = np.zeros(1, NOISE_DTYPE)[0]
    n["state"][GPS] = stream.kernel_state()
    draws = []
    for _ in range(25_000):
        draw(n)
        draws.append(n["gps"].copy())
    expected = np.random.Generator(numpys._bits).standard_normal((25_000, STREAMS["gps"][1]))
    np.testing.assert_array_equal(np.array(draws), expected)
    assert not n["imu"].any(), "a stream with no generator (off) gives zeros"


def test_noise_does_not_depend_on_chunking():
    def flown(chunks: list[int]) -> np.ndarray:
        v = hovering(SimParams(), seed=4)
        for k in chunks:
            v.step(k)
        return np.concatenate([v.x, v.est.view(np.float64)])

    np.testing.assert_array_equal(flown([3000]), flown([1, 999, 1024, 976]))


def test_estimator_converges_to_the_truth_in_hover():
    # the tilt estimate settles within about a degree of the truth: the accelerometer's
    # turn-on bias and the filter's noise leave an offset that differs from seed to seed
    # (over seeds 0-39: median 0.010 rad, the largest 0.024 rad, as a 5 s mean), so the
    # bounds hold over seeds, not at one instant of one flight
    offsets = []
    for seed in range(8):
        v = hovering(SimParams(environment=NO_WIND), seed=seed)
        v.step(15000)
        errors = []
        for _ in range(250):  # 5 s
            v.step(20)
            errors.append(np.subtract(v.estimate["euler"][:2], v.truth().euler[:2]))
        offsets.append(float(np.hypot(*np.mean(errors, axis=0))))
        if seed == 2:
            tr = v.truth()
            e = v.estimate
            assert abs(e["pos"][2] - tr.pos_W[2]) < 0.2
            np.testing.assert_allclose(e["gyro_bias"], v.sensors[0]["gyro_bias"], atol=2e-3)
    assert np.median(offsets) < 0.015
    assert max(offsets) < 0.03


def test_estimator_recovers_from_a_wrong_attitude():
    p = SimParams(sensors=NO_NOISE, environment=NO_WIND)
    v = SimVehicle(p)  # resting, disarmed
    v.step(1)
    v.est[0]["q"] = (np.cos(0.1), np.sin(0.1), 0.0, 0.0)  # 0.2 rad of roll error
    v.step(10000)
    assert abs(v.estimate["euler"][0]) < 0.05
    v.step(50000)  # the bias integral settles with the tilt (critically damped, ~7 s)
    np.testing.assert_allclose(v.estimate["euler"], 0.0, atol=2e-3)
