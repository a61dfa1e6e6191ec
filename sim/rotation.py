"""Rotations: quaternions, rotation matrices and Z-Y-X Euler angles (eq. 1, corrected).

Conventions: a quaternion is (w, x, y, z) and `q_WB` rotates body vectors into the world
(v_W = R_WB v_B). Euler angles are roll phi about x, pitch theta about y, yaw psi about z,
applied Z-Y-X: R_WB = Rz(psi) Ry(theta) Rx(phi). The paper prints element (2,3) of eq. 1 as
s(psi)s(theta)c(phi) - s(psi)s(phi); it is s(psi)s(theta)c(phi) - c(psi)s(phi) (model notes).
All functions are compiled kernels, usable from Python and from other kernels.
"""

from __future__ import annotations

import math

import numpy as np

from sim.jit import inline_kernel, kernel

__all__ = [
    "euler_from_quat",
    "quat_conj",
    "quat_from_euler",
    "quat_mul",
    "quat_normalize",
    "quat_rotate",
    "rot_from_euler",
    "rot_from_quat",
    "rot_from_quat_into",
    "rot_rows",
    "wrap_pi",
]


@kernel
def wrap_pi(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def rot_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_WB of eq. 1 (corrected), 3x3."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    R = np.empty((3, 3))
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr
    return R


@kernel
def rot_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), 3x3."""
    R = np.empty((3, 3))
    rot_from_quat_into(q, R)
    return R


@inline_kernel
def rot_rows(
    q: np.ndarray | tuple[float, float, float, float],
) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix of a unit quaternion (an array or a 4-tuple) as three row
    tuples, `R[i][j]`: kept in registers by the physics' inner loop."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@kernel
def rot_from_quat_into(q: np.ndarray, R: np.ndarray) -> None:
    """Write the rotation matrix of a unit quaternion into the 3x3 array R (no allocation)."""
    rows = rot_rows(q)
    for i in range(3):
        for j in range(3):
            R[i, j] = rows[i][j]


@kernel
def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion of the Z-Y-X Euler angles."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@kernel
def euler_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a unit quaternion; pitch clamped at +-pi/2."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@kernel
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@kernel
def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    out = np.empty(4)
    out[0] = q[0]
    out[1] = -q[1]
    out[2] = -q[2]
    out[3] = -q[3]
    return out


@kernel
def quat_normalize(q: np.ndarray) -> None:
    """Normalise in place."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@kernel
def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v for a 3-vector v."""
    return rot_from_quat(q) @ v
