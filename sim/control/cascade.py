"""The onboard cascade of eq. 15 wired for 1 kHz: setpoint to rate commands and thrust.

position P -> speed S -> attitude A -> rate R per horizontal axis, altitude by sliding mode,
heading hold on yaw (PX4's MulticopterRateControl::Run() plays this role there). This module
does the wiring: NaN-means-unset setpoints per axis, feed-forwards, norm limits, integrator
resets, the land detector and the take-off and idle logic; each loop is a kernel of its own.

Outputs, in the controller record `c`: `u` (the rate commands of eq. 11's C(s), which the
low-level processor turns into torques) and `thrust` (U1 [N]). Called by `sim.step`.
"""

from __future__ import annotations

import math

import numpy as np

from sim.control.altitude_smc import altitude_smc
from sim.control.attitude import attitude_control
from sim.control.control_math import clamp, limit_norm2, tilt_to_attitude
from sim.control.pid import PID_STATE_SIZE, pid_reset
from sim.control.position import position_axis
from sim.control.rate import rate_control
from sim.control.speed import speed_axis
from sim.jit import Record, kernel
from sim.rotation import euler_from_quat, wrap_pi
from sim.setpoint import KIND_ATTITUDE, KIND_LOCAL, KIND_NONE, KIND_RATES

CTRL_DTYPE = np.dtype(
    [
        ("armed", "f8"),  # input: motors enabled
        ("landed", "f8"),  # land detector: 1 on the ground
        ("land_timer", "f8"),
        ("contact", "f8"),  # land detector: ground contact suspected (not yet landed)
        ("pid_pos", "f8", (2, PID_STATE_SIZE)),
        ("pid_vel", "f8", (2, PID_STATE_SIZE)),
        ("yaw_hold", "f8"),  # heading held when the setpoint gives none [rad]
        ("vel_sp", "f8", (3,)),  # speed setpoint in use [m/s] (NaN: not speed-controlled)
        ("att_sp", "f8", (3,)),  # roll, pitch, yaw setpoint in use [rad]
        ("rate_sp", "f8", (3,)),  # body-rate setpoint in use [rad/s]
        ("u", "f8", (3,)),  # output: rate commands (roll, pitch, yaw)
        ("thrust", "f8"),  # output: U1 [N]
        ("s1", "f8"),  # sliding variable of eq. 17 [m/s]
    ],
    align=True,
)

TAKEOFF_MARGIN = 0.2
"""A setpoint this far above the estimated height [m] (or climbing) makes a landed vehicle
take off; below it, a landed vehicle idles."""
LAND_TIME = 0.5
"""Seconds of ground contact before the vehicle is landed."""


@kernel
def thrust_max(vp: Record) -> float:
    """The largest collective thrust U1 [N] the rotors can give."""
    return 4.0 * vp.k_thrust * vp.rotor_speed_max**2


@kernel
def cascade_reset(c: Record, yaw: float) -> None:
    """Clear every integrator and hold heading `yaw` (on arming, landing, mode changes)."""
    for i in range(2):
        pid_reset(c.pid_pos[i])
        pid_reset(c.pid_vel[i])
    c.yaw_hold = yaw
    c.u[:] = 0.0
    c.vel_sp[:] = np.nan


@kernel
def _wants_up(sp: Record, e: Record, hover: float, u1_max: float) -> bool:
    if sp.kind == KIND_LOCAL:
        if math.isfinite(sp.pos[2]):
            return sp.pos[2] - e.pos[2] > TAKEOFF_MARGIN
        if math.isfinite(sp.vel[2]):
            return sp.vel[2] > 0.1
        return math.isfinite(sp.acc[2]) and sp.acc[2] > 0.5
    if sp.kind == KIND_NONE:
        return False
    return sp.thrust * u1_max > 1.05 * hover  # attitude or rates: thrust above hover


@kernel
def _land_detector(c: Record, e: Record, hover: float, dt: float) -> None:
    """Ground contact: no vertical motion near the ground while the thrust is below what
    holds the vehicle up (or while a descent is asked for and does not happen). After
    `LAND_TIME` of contact the vehicle is landed. During contact the horizontal loops stand
    down (level attitude, integrators cleared), so a touchdown a little off the x-y setpoint
    does not make the vehicle fight the ground (PX4's "maybe landed")."""
    if c.landed != 0.0:
        c.contact = 0.0
        return
    still = abs(e.vel[2]) < 0.2 and e.pos[2] < 1.0
    sinking_asked = math.isfinite(c.vel_sp[2]) and c.vel_sp[2] < -0.1
    low = c.thrust < 0.9 * hover or (sinking_asked and c.thrust < 0.97 * hover)
    if still and low:
        c.contact = 1.0
        c.land_timer += dt
    else:
        c.contact = 0.0
        c.land_timer = 0.0
    if c.land_timer >= LAND_TIME:
        c.landed = 1.0
        c.contact = 0.0
        c.land_timer = 0.0


@kernel
def _speed_sp(c: Record, sp: Record, e: Record, cg: Record, i: int, dt: float) -> float:
    """The speed setpoint [m/s] along world axis i: the position loop's with the setpoint's
    velocity added, or the setpoint's velocity alone (NaN if unset)."""
    if math.isfinite(sp.pos[i]):
        vff = sp.vel[i] if math.isfinite(sp.vel[i]) else 0.0
        v = position_axis(c.pid_pos[i], sp.pos[i], e.pos[i], vff, cg, dt) + vff
    else:
        pid_reset(c.pid_pos[i])
        v = sp.vel[i]
    return v if sp.kind == KIND_LOCAL else 0.0


@kernel
def _tilt_sp(
    c: Record,
    sp: Record,
    e: Record,
    cg: Record,
    lim: tuple[float, float, float],
    i: int,
    vel_sp: float,
    g: float,
    dt: float,
) -> float:
    """The tilt towards world axis i: the speed loop's for speed setpoint `vel_sp` (none if
    NaN) plus the acceleration feed-forward; records the speed setpoint in use."""
    ff = sp.acc[i] / g if (sp.kind == KIND_LOCAL and math.isfinite(sp.acc[i])) else 0.0
    if math.isfinite(vel_sp):
        tilt = speed_axis(c.pid_vel[i], vel_sp, e.vel[i], cg, lim[1], lim[0], dt) + ff
    else:
        pid_reset(c.pid_vel[i])
        tilt = ff
    c.vel_sp[i] = vel_sp
    return tilt


@kernel
def _local(
    c: Record,
    sp: Record,
    e: Record,
    cg: Record,
    lim: tuple[float, float, float],
    tilt: float,
    mass: float,
    g: float,
    dt: float,
) -> None:
    """Position / velocity / acceleration control, per axis by what the setpoint sets;
    `tilt` is cos(roll) cos(pitch) of the estimate."""
    v0, v1 = _speed_sp(c, sp, e, cg, 0, dt), _speed_sp(c, sp, e, cg, 1, dt)
    vx, vy = limit_norm2(v0, v1, cg.vel_xy_max)
    if math.isfinite(vx):
        v0 = vx
    if math.isfinite(vy):
        v1 = vy
    tilt_x = _tilt_sp(c, sp, e, cg, lim, 0, v0, g, dt)
    tilt_y = _tilt_sp(c, sp, e, cg, lim, 1, v1, g, dt)
    tx, ty = limit_norm2(tilt_x, tilt_y, lim[0])
    if c.contact != 0.0:  # touching down: stay level, forget the horizontal integrals
        tx = ty = 0.0
        for i in range(2):
            pid_reset(c.pid_pos[i])
            pid_reset(c.pid_vel[i])
    roll, pitch = tilt_to_attitude(tx, ty, e.euler[2])
    c.att_sp[0], c.att_sp[1], c.att_sp[2] = roll, pitch, c.yaw_hold
    # altitude
    local = sp.kind == KIND_LOCAL
    zr = sp.pos[2] if local else np.nan
    zd_r = sp.vel[2] if (local and math.isfinite(sp.vel[2])) else 0.0
    zd_r = clamp(zd_r, -cg.vel_z_max_down, cg.vel_z_max_up)  # whatever the setpoint asks
    zdd_r = sp.acc[2] if (local and math.isfinite(sp.acc[2])) else 0.0
    if (
        local
        and not math.isfinite(zr)
        and not math.isfinite(sp.vel[2])
        and math.isfinite(sp.acc[2])
    ):
        c.thrust = mass * (clamp(zdd_r, -g, cg.acc_z_max) + g) / max(tilt, 0.5)
        c.s1 = 0.0
        c.vel_sp[2] = np.nan
    else:
        u1, s1 = altitude_smc(
            zr if math.isfinite(zr) else 0.0,
            zd_r,
            zdd_r,
            e.pos[2],
            e.vel[2],
            tilt,
            mass,
            g,
            cg,
            lim[2],
            math.isfinite(zr),
        )
        c.thrust = u1
        c.s1 = s1
        c.vel_sp[2] = zd_r


@kernel
def cascade_limits(cg: Record) -> tuple[float, float, float]:
    """The limits the cascade takes from its gains through trigonometry: tan of the tilt
    limit, tan of the speed integral's, cos of the tilt limit. Taken once per call of the
    1 kHz loop, not at every step: they were 6 of the step's transcendental functions."""
    return (
        math.tan(math.radians(cg.tilt_max_deg)),
        math.tan(math.radians(cg.vel_i_max_deg)),
        math.cos(math.radians(cg.tilt_max_deg)),
    )


@kernel
def cascade_update(
    c: Record, sp: Record, e: Record, cg: Record, vp: Record, g: float, dt: float
) -> None:
    """One 1 kHz step of the whole cascade; writes `c.u` and `c.thrust`."""
    cascade_step(c, sp, e, cg, cascade_limits(cg), vp, g, dt)


@kernel
def cascade_step(
    c: Record,
    sp: Record,
    e: Record,
    cg: Record,
    lim: tuple[float, float, float],
    vp: Record,
    g: float,
    dt: float,
) -> None:
    """`cascade_update` with `cg`'s `cascade_limits` given."""
    mass = vp.mass + vp.payload_mass
    hover = mass * g
    u1_max = thrust_max(vp)
    if c.armed == 0.0:
        cascade_reset(c, e.euler[2])
        c.thrust = 0.0
        c.rate_sp[:] = 0.0
        _land_detector(c, e, hover, dt)
        return
    if c.landed != 0.0:
        if not _wants_up(sp, e, hover, u1_max):
            cascade_reset(c, e.euler[2] if not math.isfinite(sp.yaw) else sp.yaw)
            c.thrust = 0.0
            c.rate_sp[:] = 0.0
            c.att_sp[0], c.att_sp[1], c.att_sp[2] = 0.0, 0.0, c.yaw_hold
            return
        c.landed = 0.0
        c.land_timer = 0.0
    if math.isfinite(sp.yaw):
        c.yaw_hold = wrap_pi(sp.yaw)
    elif math.isfinite(sp.yaw_rate):
        c.yaw_hold = wrap_pi(c.yaw_hold + sp.yaw_rate * dt)
    if sp.kind == KIND_ATTITUDE:
        r, p, y = euler_from_quat(sp.q)
        # the tilt limit as for position and speed: on roll and pitch together
        r, p = limit_norm2(r, p, math.radians(cg.tilt_max_deg))
        c.yaw_hold = y
        c.att_sp[0], c.att_sp[1], c.att_sp[2] = r, p, y
        c.thrust = clamp(sp.thrust, 0.0, 1.0) * u1_max
        c.vel_sp[:] = np.nan
        attitude_control(
            c.att_sp, e.euler, math.cos(e.euler[0]), math.cos(e.euler[1]), cg, c.rate_sp
        )
    elif sp.kind == KIND_RATES:
        rmax = math.radians(cg.rate_max_deg)
        ymax = math.radians(cg.yaw_rate_max_deg)
        c.rate_sp[0] = clamp(sp.rates[0], -rmax, rmax)
        c.rate_sp[1] = clamp(sp.rates[1], -rmax, rmax)
        c.rate_sp[2] = clamp(sp.rates[2], -ymax, ymax)
        c.yaw_hold = e.euler[2]
        c.thrust = clamp(sp.thrust, 0.0, 1.0) * u1_max
        c.vel_sp[:] = np.nan
    else:
        # the attitude's cosines, for the altitude's tilt compensation and the attitude
        # loop's kinematics: taken once (the estimate does not change in between)
        cr, cp = math.cos(e.euler[0]), math.cos(e.euler[1])
        _local(c, sp, e, cg, lim, cr * cp, mass, g, dt)
        attitude_control(c.att_sp, e.euler, cr, cp, cg, c.rate_sp)
    c.thrust = clamp(c.thrust, 0.0, u1_max)
    rate_control(c.rate_sp, e.omega, cg, c.u)
    _land_detector(c, e, hover, dt)
