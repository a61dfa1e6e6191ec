"""Integration of the full model over one control step, for a tile of vehicles at once,
with ground contact.

The rotor commands are held over the step (1 ms). The motors' first-order lag is linear in
the rotor speed, so it is solved exactly: w(t) = c + (w0 - c) exp(-t / tau_m). The lag of
1 ms (Table I) with the rate loop's gain K_rp K_a = 190 is what makes the model stiff
(forward Euler at 1 ms is unstable, model notes); solved exactly, it leaves the rigid body,
whose own motion is far slower than a step, to one classical RK4 step.

That step's stages see the rotors through their speeds (momentum and rotor drag) and the
squares of their speeds (thrusts and moments). Given the exact w(t) at the stages' times,
RK4 would weigh the forcing as Simpson's rule does, which misses the exponential's mean over
a step as long as tau_m by 2e-4 of the jump, enough for 23 mm over a 10 s flight. Instead,
each stage gets the value of w and of w^2 that makes the step exact for a body whose
attitude is frozen: the mid stages' (both the same) and the last one's are chosen so that
RK4's weights give the exact mean of the forcing over the step (the velocity's and the
rates' change) and its exact mean weighted by the time left (the position's and the
attitude's). The values are c + (w0 - c) beta for w and c^2 + 2 c (w0 - c) beta +
(w0 - c)^2 beta2 for w^2, with `BETA`'s factors for exp(-t / tau_m) and exp(-2 t / tau_m),
which tend to those exponentials at the stages' times t as the step shrinks.
tests/sim/test_integrate.py measures the error against a tight reference solution.

The vehicles of a tile lie side by side: each row of the layout below is `LANES` wide, one
entry per vehicle, so the loop over them runs the same arithmetic on consecutive memory and
is compiled to vector instructions (AVX: 4 or 8 vehicles per instruction). Arithmetic on
vectors is IEEE arithmetic, lane by lane: a vehicle gets the same bits in any lane of any
tile, alone or batched.

Ground contact (the ground is the plane z = 0 of the world frame): the vehicle rests without
bouncing or sinking. Resting, its position, velocity and rates are held; it lifts off when
the thrust at the step's start exceeds its weight. In flight, a step that ends below the
ground ends in touchdown at z = 0, level, keeping the heading.
"""

from __future__ import annotations

import math

import numpy as np

from sim.dynamics.motors import rotor_wrench_sq
from sim.dynamics.rigid_body import (
    ACC,
    IMPACT,
    N_BODY,
    NX,
    OMEGA,
    ON_GROUND,
    POS,
    QUAT,
    ROTOR,
    VEL,
    Airframe,
    Body,
    airframe,
    derivative,
)
from sim.jit import Record, inline_kernel, kernel

LANES = 8
"""Vehicles per tile: eight float64 fill an AVX-512 register."""
ROTOR_CMD = NX
"""The rotor speed commands held over the step [rad/s], 4 rows after the state's."""
WIND_W = NX + 4
"""The wind now [m/s, world ENU], 3 rows."""
GUST_W = NX + 7
"""The wind's gust filter state [m/s, world ENU], 3 rows."""
LAG = NX + 10
"""The motors' lag over a step, exp(-dt / tau_m), 1 row; then `BETA`."""
BETA = NX + 11
"""The stages' factors (`_betas`) for exp(-t / tau_m), mid then last, and for exp(-2 t /
tau_m), mid then last: 4 rows, and then the `Airframe`, a row per field (set from the
records at every call)."""
AIRFRAME = NX + 15
TILE_ROWS = AIRFRAME + len(Airframe._fields)


@kernel
def _betas(x: float) -> tuple[float, float]:
    """The mid and the last stages' factors for a forcing exp(-t / tau) over a step of
    x = dt / tau. RK4 weighs the stages 1/6, 4/6 (the mid ones together) and 1/6 in the
    velocity's change, 1/6, 2/6 and 0 (times dt) in the position's: equal to the exact
    mean m and time-weighted mean mb of the forcing, with 1 at the first stage, when the mid
    stages have 3 mb - 1/2 and the last 6 m - 12 mb + 1."""
    r = 1.0 / x
    decayed = -math.expm1(-x)  # 1 - exp(-x)
    m = r * decayed  # mean of exp(-t / tau) over the step
    mb = r - r * r * decayed  # mean of (1 - t / dt) exp(-t / tau)
    return 3.0 * mb - 0.5, 6.0 * m - 12.0 * mb + 1.0


@kernel
def load_constants(X: np.ndarray, lane: int, vp: Record, env: Record, dt: float) -> None:
    """Write the constants of vehicle `lane` of tile `X` from its records."""
    x = dt / vp.motor_tau
    X[LAG * LANES + lane] = math.exp(-x)
    mid, last = _betas(x)
    mid2, last2 = _betas(2.0 * x)
    X[BETA * LANES + lane] = mid
    X[(BETA + 1) * LANES + lane] = last
    X[(BETA + 2) * LANES + lane] = mid2
    X[(BETA + 3) * LANES + lane] = last2
    p = airframe(vp, env)
    for k in range(len(p)):
        X[(AIRFRAME + k) * LANES + lane] = p[k]


@inline_kernel
def _at(row: int, lane: int) -> np.uint64:
    """Where vehicle `lane`'s entry of row `row` is in its tile. Unsigned: numba wraps a
    signed index that may be negative, a select the vectorizer cannot see through."""
    return np.uint64(row * LANES + lane)


@inline_kernel
def _row(X: np.ndarray, row: int, lane: int) -> float:
    return X[_at(row, lane)]


@inline_kernel
def _put(X: np.ndarray, row: int, lane: int, v: float) -> None:
    X[_at(row, lane)] = v


@inline_kernel
def _airframe_at(X: np.ndarray, lane: int) -> Airframe:
    a = AIRFRAME
    return Airframe(
        _row(X, a, lane),
        _row(X, a + 1, lane),
        _row(X, a + 2, lane),
        _row(X, a + 3, lane),
        _row(X, a + 4, lane),
        _row(X, a + 5, lane),
        _row(X, a + 6, lane),
        _row(X, a + 7, lane),
        _row(X, a + 8, lane),
        _row(X, a + 9, lane),
        _row(X, a + 10, lane),
        _row(X, a + 11, lane),
        _row(X, a + 12, lane),
        _row(X, a + 13, lane),
        _row(X, a + 14, lane),
    )


assert N_BODY == 13 and len(Airframe._fields) == 15, "written out for these sizes"


@inline_kernel
def _add(s: Body, a: float, k: Body) -> Body:
    """s + a k, entry by entry."""
    return (
        s[0] + a * k[0],
        s[1] + a * k[1],
        s[2] + a * k[2],
        s[3] + a * k[3],
        s[4] + a * k[4],
        s[5] + a * k[5],
        s[6] + a * k[6],
        s[7] + a * k[7],
        s[8] + a * k[8],
        s[9] + a * k[9],
        s[10] + a * k[10],
        s[11] + a * k[11],
        s[12] + a * k[12],
    )


@inline_kernel
def _slope(k1: Body, k2: Body, k3: Body, k4: Body) -> Body:
    """RK4's weighted slope k1 + 2 k2 + 2 k3 + k4, entry by entry."""
    return (
        k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0],
        k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1],
        k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2],
        k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3],
        k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4],
        k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5],
        k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6],
        k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7],
        k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8],
        k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9],
        k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10],
        k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11],
        k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12],
    )


@inline_kernel
def _lagged(
    c: tuple[float, float, float, float], w0: tuple[float, float, float, float], a: float
) -> tuple[float, float, float, float]:
    """c + (w0 - c) a, rotor by rotor: the motors' exact solution if `a` is the lag factor."""
    return (
        c[0] + (w0[0] - c[0]) * a,
        c[1] + (w0[1] - c[1]) * a,
        c[2] + (w0[2] - c[2]) * a,
        c[3] + (w0[3] - c[3]) * a,
    )


@inline_kernel
def _squared(
    c: tuple[float, float, float, float],
    w0: tuple[float, float, float, float],
    a: float,
    a2: float,
) -> tuple[float, float, float, float]:
    """c^2 + 2 c (w0 - c) a + (w0 - c)^2 a2, rotor by rotor: (c + (w0 - c) e)^2 with the
    factor `a` for e and `a2` for e^2."""
    d0, d1, d2, d3 = w0[0] - c[0], w0[1] - c[1], w0[2] - c[2], w0[3] - c[3]
    return (
        c[0] * c[0] + 2.0 * c[0] * d0 * a + d0 * d0 * a2,
        c[1] * c[1] + 2.0 * c[1] * d1 * a + d1 * d1 * a2,
        c[2] * c[2] + 2.0 * c[2] * d2 * a + d2 * d2 * a2,
        c[3] * c[3] + 2.0 * c[3] * d3 * a + d3 * d3 * a2,
    )


@inline_kernel
def _step_lane(X: np.ndarray, lane: int, dt: float) -> None:
    """One step of vehicle `lane`, contact included but for levelling at a touchdown."""
    s = (
        _row(X, POS, lane),
        _row(X, POS + 1, lane),
        _row(X, POS + 2, lane),
        _row(X, VEL, lane),
        _row(X, VEL + 1, lane),
        _row(X, VEL + 2, lane),
        _row(X, QUAT, lane),
        _row(X, QUAT + 1, lane),
        _row(X, QUAT + 2, lane),
        _row(X, QUAT + 3, lane),
        _row(X, OMEGA, lane),
        _row(X, OMEGA + 1, lane),
        _row(X, OMEGA + 2, lane),
    )
    w0 = (
        _row(X, ROTOR, lane),
        _row(X, ROTOR + 1, lane),
        _row(X, ROTOR + 2, lane),
        _row(X, ROTOR + 3, lane),
    )
    c = (
        _row(X, ROTOR_CMD, lane),
        _row(X, ROTOR_CMD + 1, lane),
        _row(X, ROTOR_CMD + 2, lane),
        _row(X, ROTOR_CMD + 3, lane),
    )
    wind = (_row(X, WIND_W, lane), _row(X, WIND_W + 1, lane), _row(X, WIND_W + 2, lane))
    p = _airframe_at(X, lane)
    w_end = _lagged(c, w0, _row(X, LAG, lane))
    mid, last = _row(X, BETA, lane), _row(X, BETA + 1, lane)
    mid2, last2 = _row(X, BETA + 2, lane), _row(X, BETA + 3, lane)
    w_mid, sq_mid = _lagged(c, w0, mid), _squared(c, w0, mid, mid2)
    w_last, sq_last = _lagged(c, w0, last), _squared(c, w0, last, last2)
    sq0 = (w0[0] * w0[0], w0[1] * w0[1], w0[2] * w0[2], w0[3] * w0[3])
    k1 = derivative(s, w0, sq0, wind, p)
    k2 = derivative(_add(s, 0.5 * dt, k1), w_mid, sq_mid, wind, p)
    k3 = derivative(_add(s, 0.5 * dt, k2), w_mid, sq_mid, wind, p)
    k4 = derivative(_add(s, dt, k3), w_last, sq_last, wind, p)
    f = _add(s, dt / 6.0, _slope(k1, k2, k3, k4))
    qw, qx, qy, qz = f[QUAT], f[QUAT + 1], f[QUAT + 2], f[QUAT + 3]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    f = (f[0], f[1], f[2], f[3], f[4], f[5], qw / n, qx / n, qy / n, qz / n, f[10], f[11], f[12])
    # contact by selection, not branches: branches would keep the loop from vectorizing
    weight = (p.mass + p.payload_mass) * p.gravity
    resting = (_row(X, ON_GROUND, lane) > 0.5) & (weight >= rotor_wrench_sq(sq0, p)[0])
    touchdown = (not resting) & (f[POS + 2] < 0.0)
    # the speed where the step crossed z = 0, its acceleration taken as constant
    vz, az = f[VEL + 2], (f[VEL + 2] - s[VEL + 2]) / dt
    crossing = vz * vz - 2.0 * az * f[POS + 2]
    last_impact = _row(X, IMPACT, lane)
    impact = math.sqrt(crossing if crossing > 0.0 else 0.0) if touchdown else last_impact
    if resting:
        f = s
    if resting | touchdown:  # on the ground: at z = 0, still
        f = (f[0], f[1], 0.0, 0.0, 0.0, 0.0, f[6], f[7], f[8], f[9], 0.0, 0.0, 0.0)
    # written out: a tuple indexed in a loop becomes a switch, which does not vectorize
    _put(X, 0, lane, f[0])
    _put(X, 1, lane, f[1])
    _put(X, 2, lane, f[2])
    _put(X, 3, lane, f[3])
    _put(X, 4, lane, f[4])
    _put(X, 5, lane, f[5])
    _put(X, 6, lane, f[6])
    _put(X, 7, lane, f[7])
    _put(X, 8, lane, f[8])
    _put(X, 9, lane, f[9])
    _put(X, 10, lane, f[10])
    _put(X, 11, lane, f[11])
    _put(X, 12, lane, f[12])
    _put(X, ROTOR + 0, lane, w_end[0])
    _put(X, ROTOR + 1, lane, w_end[1])
    _put(X, ROTOR + 2, lane, w_end[2])
    _put(X, ROTOR + 3, lane, w_end[3])
    _put(X, ON_GROUND, lane, 1.0 if resting | touchdown else 0.0)
    _put(X, ACC + 0, lane, (f[VEL + 0] - s[VEL + 0]) / dt)
    _put(X, ACC + 1, lane, (f[VEL + 1] - s[VEL + 1]) / dt)
    _put(X, ACC + 2, lane, (f[VEL + 2] - s[VEL + 2]) / dt)
    _put(X, IMPACT, lane, impact)


@kernel
def _level_keep_yaw(X: np.ndarray, lane: int) -> None:
    """A vehicle just down on the ground: level, with the heading it had."""
    qw, qx = _row(X, QUAT, lane), _row(X, QUAT + 1, lane)
    qy, qz = _row(X, QUAT + 2, lane), _row(X, QUAT + 3, lane)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    _put(X, QUAT, lane, math.cos(0.5 * yaw))
    _put(X, QUAT + 1, lane, 0.0)
    _put(X, QUAT + 2, lane, 0.0)
    _put(X, QUAT + 3, lane, math.sin(0.5 * yaw))


@kernel
def step_tile(X: np.ndarray, count: int, dt: float) -> None:
    """Advance the first `count` vehicles of tile `X` by one control step `dt` with their
    rotor commands held; their constants loaded (`load_constants`)."""
    for lane in range(count):  # compiled to vector instructions
        _step_lane(X, lane, dt)
    for lane in range(count):  # a touchdown's levelling, rare: no need to vectorize it
        tilted = _row(X, QUAT + 1, lane) != 0.0 or _row(X, QUAT + 2, lane) != 0.0
        if _row(X, ON_GROUND, lane) != 0.0 and tilted:
            _level_keep_yaw(X, lane)
