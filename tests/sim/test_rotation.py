"""Rotations: eq. 1 as corrected, quaternions, Euler angles."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.rotation import (
    euler_from_quat,
    quat_conj,
    quat_from_euler,
    quat_mul,
    rot_from_euler,
    rot_from_quat,
    wrap_pi,
)

angle = st.floats(-math.pi, math.pi)
pitch = st.floats(-1.5, 1.5)


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle)
def test_rotation_is_orthonormal_with_det_plus_one(r, p, y):
    R = rot_from_euler(r, p, y)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle)
def test_quaternion_and_euler_give_the_same_rotation(r, p, y):
    np.testing.assert_allclose(
        rot_from_quat(quat_from_euler(r, p, y)), rot_from_euler(r, p, y), atol=1e-12
    )
    r2, p2, y2 = euler_from_quat(quat_from_euler(r, p, y))
    np.testing.assert_allclose([wrap_pi(r2 - r), p2 - p, wrap_pi(y2 - y)], 0, atol=1e-9)


def test_element_2_3_is_the_corrected_one():
    # the paper prints s(psi)s(theta)c(phi) - s(psi)s(phi); it is ... - c(psi)s(phi)
    r, p, y = 0.3, -0.2, 1.1
    R = rot_from_euler(r, p, y)
    expected = math.sin(y) * math.sin(p) * math.cos(r) - math.cos(y) * math.sin(r)
    assert R[1, 2] == expected
    misprint = math.sin(y) * math.sin(p) * math.cos(r) - math.sin(y) * math.sin(r)
    assert abs(R[1, 2] - misprint) > 0.05


def test_thrust_direction_matches_eq_4():
    # eq. 4: x_ddot, y_ddot, z_ddot are U1/m times the third column of R
    for r, p, y in [(0.01, 0.02, 0.3), (-0.03, 0.01, -2.0), (0.2, -0.1, 0.7)]:
        col = rot_from_euler(r, p, y)[:, 2]
        eq4 = [
            math.sin(y) * math.sin(r) + math.cos(y) * math.sin(p) * math.cos(r),
            math.sin(y) * math.sin(p) * math.cos(r) - math.cos(y) * math.sin(r),
            math.cos(r) * math.cos(p),
        ]
        np.testing.assert_allclose(col, eq4, atol=1e-15)


def test_small_angles_are_linear():
    # at small angles, a positive pitch tilts thrust to +x and a positive roll to -y (ENU/FLU)
    col = rot_from_euler(0.01, 0.02, 0.0)[:, 2]
    np.testing.assert_allclose(col, [0.02, -0.01, 1.0], atol=5e-4)


def test_quaternion_product_and_conjugate():
    q = quat_from_euler(0.1, 0.2, 0.3)
    np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-15)
    a, b = quat_from_euler(0.1, 0, 0), quat_from_euler(0, 0.2, 0)
    np.testing.assert_allclose(
        rot_from_quat(quat_mul(a, b)), rot_from_quat(a) @ rot_from_quat(b), atol=1e-14
    )
