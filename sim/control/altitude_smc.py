"""The altitude controller of Sec. IV.B: sliding mode, eqs. 17-19 as corrected.

s1 = c1 (z_r - z) + (z_r_dot - z_dot)                                        (17)
s1_dot = -eps1 sgn(s1) - k1 s1                                               (18)
U1 = m / (cos(phi) cos(theta)) [c1 (z_r_dot - z_dot) + z_r_ddot + eps1 sgn(s1) + k1 s1 + g]  (19)

Eq. 19 prints z_r_dot where eq. 18 needs z_r_ddot (model notes). sgn is replaced by the
boundary layer sat(s1 / phi) against chattering (the pure sgn stays selectable). Two limits
that a real vehicle needs and the paper omits: c1 (z_r - z) is limited to the climb and
descent speed limits (so a 10 m step does not ask for 10 m/s), and the commanded vertical
acceleration is limited. With no height setpoint (velocity control), the c1 (z_r - z) term is
zero and the surface is the speed error alone.
"""

from __future__ import annotations

from sim.control.control_math import clamp, sat, sign
from sim.jit import Record, kernel


@kernel
def altitude_smc(
    z_r: float,
    zd_r: float,
    zdd_r: float,
    z: float,
    zd: float,
    tilt: float,
    mass: float,
    g: float,
    cg: Record,
    cos_tilt_max: float,
    use_height: bool,
) -> tuple[float, float]:
    """(U1 [N], s1 [m/s]) for reference (z_r, z_r_dot, z_r_ddot) and estimate (z, z_dot),
    `tilt` cos(phi) cos(theta); the tilt compensation stops at `cos_tilt_max`, the cosine of
    `cg.tilt_max_deg`."""
    e2 = zd_r - zd
    lead = 0.0
    lead_dot = 0.0
    if use_height:
        lead = cg.alt_c1 * (z_r - z)
        limited = clamp(lead, -cg.vel_z_max_down, cg.vel_z_max_up)
        if limited == lead:
            lead_dot = cg.alt_c1 * e2
        lead = limited
    s1 = lead + e2
    shape = sign(s1) if cg.alt_pure_sign != 0.0 else sat(s1 / cg.alt_phi)
    reach = cg.alt_eps * shape
    acc = clamp(lead_dot + zdd_r + reach + cg.alt_k1 * s1, -g, cg.acc_z_max)
    return mass * (acc + g) / max(tilt, cos_tilt_max), s1
