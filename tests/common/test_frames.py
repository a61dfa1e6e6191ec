"""The one frame boundary: ENU/FLU inside, NED/FRD on MAVLink; both ways, and geodetic."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common.frames import (
    _Q_FLU_FRD,
    _Q_NED_ENU,
    enu_to_ned,
    euler_enu_to_ned,
    euler_ned_to_enu,
    geodetic_to_local,
    local_to_geodetic,
    ned_to_enu,
    quat_enu_flu_to_ned_frd,
    quat_ned_frd_to_enu_flu,
    rates_flu_to_frd,
    rates_frd_to_flu,
    yaw_enu_to_ned,
)
from sim.rotation import euler_from_quat, quat_from_euler, rot_from_quat

vec = st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3)
angle = st.floats(-3.1, 3.1)


def test_axes_swap_as_documented():
    np.testing.assert_array_equal(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])  # east 1
    assert yaw_enu_to_ned(0.0) == math.pi / 2  # facing east = heading 90 deg
    assert abs(yaw_enu_to_ned(math.pi / 2)) < 1e-15  # facing north = heading 0
    np.testing.assert_array_equal(rates_flu_to_frd([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])


@settings(max_examples=100, deadline=None)
@given(vec)
def test_vectors_round_trip(v):
    np.testing.assert_allclose(ned_to_enu(enu_to_ned(v)), v)
    np.testing.assert_allclose(rates_frd_to_flu(rates_flu_to_frd(v)), v)


@settings(max_examples=200, deadline=None)
@given(angle, st.floats(-1.5, 1.5), angle)
def test_attitudes_round_trip_and_agree_with_euler(r, p, y):
    q = quat_from_euler(r, p, y)
    q_ned = quat_enu_flu_to_ned_frd(q)
    back = quat_ned_frd_to_enu_flu(q_ned)
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-12
    # the quaternion route and the Euler route give the same NED attitude
    r2, p2, y2 = euler_from_quat(q_ned)
    e = euler_enu_to_ned(r, p, y)
    np.testing.assert_allclose(
        rot_from_quat(quat_from_euler(r2, p2, y2)), rot_from_quat(quat_from_euler(*e)), atol=1e-9
    )
    np.testing.assert_allclose(euler_ned_to_enu(*e), (r, p, y), atol=1e-12)


def test_a_body_vector_maps_consistently():
    # a forward-pointing body axis, yawed to face north, points north in NED
    q = quat_from_euler(0.0, 0.0, math.pi / 2)  # ENU: facing north
    fwd_ned = rot_from_quat(quat_enu_flu_to_ned_frd(q)) @ np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(fwd_ned, [1.0, 0.0, 0.0], atol=1e-12)
    down_ned = rot_from_quat(quat_enu_flu_to_ned_frd(q)) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(down_ned, [0.0, 0.0, 1.0], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(vec, st.floats(-80, 80), st.floats(-179, 179))
def test_geodetic_round_trip(v, lat0, lon0):
    origin = (lat0, lon0, 10.0)
    lat, lon, alt = local_to_geodetic(v, origin)
    np.testing.assert_allclose(geodetic_to_local(lat, lon, alt, origin), v, atol=1e-6)


def test_one_degree_of_latitude_is_about_111_km():
    lat, _, _ = local_to_geodetic([0.0, 1000.0, 0.0], (31.0, 121.0, 0.0))
    assert (lat - 31.0) * 110_850 == pytest.approx(1000.0, rel=0.01)


def _numpy_quat(q_from, q_to, q, conj):
    # the conversions as numpy computes them (products, the norm, the division, the sign)
    def mul(a, b):
        a0, a1, a2, a3 = a
        b0, b1, b2, b3 = b
        return np.array(
            [
                a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
            ]
        )

    flip = np.array([1.0, -1.0, -1.0, -1.0]) if conj else np.ones(4)
    r = mul(mul(np.asarray(q_from) * flip, np.asarray(q, float)), np.asarray(q_to) * flip)
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = r / np.linalg.norm(r)
    return -unit if unit[0] < 0 else unit


def test_quaternions_change_frames_to_the_byte_as_numpy_does():
    rng = np.random.default_rng(7)
    odd = [(0.0, 0.0, 0.0, 0.0), (1e-200, 0.0, 0.0, 0.0), (-1e-200, 0.0, -0.0, 0.0)]
    qs = [*odd, *rng.normal(size=(2000, 4)), *(rng.normal(size=(200, 4)) * 1e-160)]
    for q in qs:
        for f, conj in ((quat_enu_flu_to_ned_frd, False), (quat_ned_frd_to_enu_flu, True)):
            want = _numpy_quat(_Q_NED_ENU, _Q_FLU_FRD, q, conj)
            assert f(q).tobytes() == want.tobytes(), (f.__name__, q)
