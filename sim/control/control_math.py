"""Pure helpers shared by the control loops (PX4's ControlMath): limits and conversions."""

from __future__ import annotations

import math

from sim.jit import kernel


@kernel
def clamp(v: float, lo: float, hi: float) -> float:
    """v limited to [lo, hi]."""
    return min(hi, max(lo, v))


@kernel
def sat(v: float) -> float:
    """The boundary-layer saturation: v inside [-1, 1], its sign outside."""
    return min(1.0, max(-1.0, v))


@kernel
def sign(v: float) -> float:
    """sgn(v), with sgn(0) = 0."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@kernel
def limit_norm2(x: float, y: float, limit: float) -> tuple[float, float]:
    """(x, y) scaled down, keeping its direction, so that its length is at most `limit`."""
    n = math.sqrt(x * x + y * y)
    if n > limit and n > 0.0:
        k = limit / n
        return x * k, y * k
    return x, y


@kernel
def tilt_to_attitude(tilt_x: float, tilt_y: float, yaw: float) -> tuple[float, float]:
    """(roll, pitch) that point the thrust along (tilt_x, tilt_y, 1) in world ENU at heading yaw.

    The exact inverse of eq. 4's thrust direction; at small angles pitch = c(psi) tx + s(psi) ty
    and roll = s(psi) tx - c(psi) ty. `tilt_*` are tangents (horizontal over vertical thrust).
    """
    c, s = math.cos(yaw), math.sin(yaw)
    bx = c * tilt_x + s * tilt_y  # thrust direction in the heading frame
    by = -s * tilt_x + c * tilt_y
    n = math.sqrt(bx * bx + by * by + 1.0)
    pitch = math.atan2(bx, 1.0)
    roll = math.asin(clamp(-by / n, -1.0, 1.0))
    return roll, pitch
