"""Each onboard loop alone, with the paper's gains: PID mechanics, then step responses of the
rate, attitude, speed and position loops on the identified models, and the altitude SMC.

The figures found here are collected in docs/controllers.md next to the model notes'."""

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from common.param_schema import to_record
from sim.control.altitude_smc import altitude_smc
from sim.control.attitude import attitude_control
from sim.control.pid import PID
from sim.control.rate import rate_control
from sim.gains import ControllerGains
from sim.offline import fly
from sim.params import SimParams
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle

G = to_record(ControllerGains())[0]
DT = 1e-3


def step_info(t, y, final):
    """(overshoot %, 2 % settling time) of a step response towards `final`."""
    over = max(0.0, (y.max() - final) / abs(final) * 100.0)
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    settle = t[outside[-1] + 1] if len(outside) and outside[-1] + 1 < len(t) else t[0]
    return over, settle


# --- PID mechanics (PX4 style: all-zero case first) -------------------------------------


def test_pid_all_zero_case():
    pid = PID(1.0, 1.0, 0.5)
    assert pid.update(0.0, 0.0, DT) == 0.0


def test_pid_proportional_and_integral():
    pid = PID(2.0, 0.5, 0.0)
    assert pid.update(1.0, 0.0, DT) == pytest.approx(2.0 + 2.0 / 0.5 * 1e-3)
    for _ in range(999):
        out = pid.update(1.0, 0.0, DT)
    assert pid.integral == pytest.approx(1.0)
    assert out == pytest.approx(2.0 + 4.0 * 1.0)


def test_pid_integral_removes_steady_error_on_a_first_order_plant():
    pid = PID(0.5, 1.0, 0.0)
    y = 0.0
    for _ in range(20000):
        u = pid.update(1.0, y, DT)
        y += DT * (2.0 * u - y - 0.3)  # plant with a constant disturbance
    assert y == pytest.approx(1.0, abs=1e-4)


def test_pid_anti_windup_stops_the_integral_while_saturated():
    # GIVEN an output limit the error cannot overcome
    pid = PID(1.0, 0.1, 0.0, out_max=0.5)
    # WHEN the error persists for 1000 steps
    for _ in range(1000):
        out = pid.update(10.0, 0.0, DT)
    # THEN the output sits at the limit and the integral has not wound up
    assert out == 0.5
    assert pid.integral < 0.01


def test_pid_integral_contribution_is_limited():
    pid = PID(1.0, 1.0, 0.0, i_max=0.2, out_max=10.0)
    for _ in range(5000):
        pid.update(1.0, 0.0, DT)
    assert pid.integral == pytest.approx(0.2)


def test_pid_derivative_of_measurement_ignores_a_reference_step():
    kick = PID(1.0, 1e9, 1.0)  # differentiates the error
    smooth = PID(1.0, 1e9, 1.0)  # given the reference's rate (0): D on measurement
    kick.update(0.0, 0.0, DT)
    smooth.update(0.0, 0.0, DT, ref_rate=0.0)
    assert kick.update(1.0, 0.0, DT) > 10.0
    assert smooth.update(1.0, 0.0, DT, ref_rate=0.0) == pytest.approx(1.0)


def test_pid_derivative_is_filtered():
    pid = PID(1.0, 1e9, 0.5, n=10.0)
    pid.update(0.0, 0.0, DT)
    first = pid.update(1.0, 0.0, DT)  # unfiltered would be 1 + 0.5 / 1e-3 = 501
    assert 1.0 < first < 30.0


# --- rate and attitude loops on C(s) = 19 / (0.001 s + 1) with integrators ---------------


def rate_loop_response(rate_sp: float, seconds: float, tau: float = 0.001, k_a: float = 19.0):
    """Closed rate loop on the identified C(s); returns (t, rate)."""
    u = np.zeros(3)
    rate = np.zeros(3)
    acc = 0.0
    a = math.exp(-DT / tau)
    out = []
    for _ in range(int(seconds / DT)):
        rate_control(np.array([rate_sp, 0.0, 0.0]), rate, G, u)
        acc = k_a * u[0] + (acc - k_a * u[0]) * a
        rate[0] += acc * DT
        out.append(rate[0])
    return np.arange(1, len(out) + 1) * DT, np.array(out)


def test_rate_loop_step_is_fast_and_does_not_overshoot():
    t, y = rate_loop_response(1.0, 0.1)
    over, settle = step_info(t, y, 1.0)
    # model notes: K_rp K_a = 190 with a 1 ms lag; continuous poles at -255 and -745 rad/s
    assert over < 1.0
    assert settle < 0.03
    assert y[-1] == pytest.approx(1.0, abs=1e-6)


def test_attitude_loop_step_is_first_order_at_12_rad_s():
    u = np.zeros(3)
    rate_sp = np.zeros(3)
    att = np.zeros(3)
    rate = np.zeros(3)
    acc = 0.0
    a = math.exp(-DT / 0.001)
    ys = []
    for _ in range(1000):
        attitude_control(
            np.array([0.1, 0.0, 0.0]), att, math.cos(att[0]), math.cos(att[1]), G, rate_sp
        )
        rate_control(rate_sp, rate, G, u)
        acc = 19.0 * u[0] + (acc - 19.0 * u[0]) * a
        rate[0] += acc * DT
        att[0] += rate[0] * DT
        ys.append(att[0])
    t = np.arange(1, 1001) * DT
    y = np.array(ys)
    over, settle = step_info(t, y, 0.1)
    assert over < 1.0
    # a first-order loop at K_ap = 12 rad/s reaches 63 % after ~1/12 s
    t63 = t[np.argmax(y >= 0.1 * (1 - math.exp(-1)))]
    assert t63 == pytest.approx(1 / 12, abs=0.015)
    assert settle < 0.45


# --- speed and position loops on the identified model (eqs. 12 and 14) -------------------


def reduced_vehicle(controller: ControllerGains | None = None) -> SimVehicle:
    p = SimParams() if controller is None else SimParams(controller=controller)
    return SimVehicle(p, model="reduced", position=(0, 0, 3.0), airborne=True)


def test_speed_loop_step_on_the_identified_model():
    v = reduced_vehicle()
    r = fly(
        v,
        lambda t: local_setpoint(pos=(np.nan, np.nan, 3.0), vel=(1.0, np.nan, 0.0), yaw=0.0),
        20.0,
    )
    over, settle = step_info(r.t, r.est_vel[:, 0], 1.0)
    # Z-N tuning aims at quarter-amplitude decay, so a speed *step* overshoots a lot (61 %
    # here, docs/controllers.md); the position loop never asks for steps. Fig. 8: ~1 s delay.
    assert 40.0 < over < 70.0
    assert settle < 8.0
    assert r.est_vel[-1, 0] == pytest.approx(1.0, abs=0.01)
    t_half = r.t[np.argmax(r.est_vel[:, 0] >= 0.5)]
    assert 0.8 < t_half < 2.0


def ramp(t: float, ff: bool) -> np.ndarray:
    """The 10 m ramp at 1 m/s of Fig. 7, starting at t = 2 s."""
    x = min(10.0, max(0.0, t - 2.0))
    vx = 1.0 if 2.0 <= t < 12.0 else 0.0
    return local_setpoint(pos=(x, 0.0, 3.0), vel=(vx if ff else np.nan, np.nan, np.nan), yaw=0.0)


def test_position_ramp_on_the_identified_model_matches_the_model_notes():
    # model notes: on the identified model the paper's gains give ~12 % overshoot, ~1.2 m lag
    # (with the derivative on the measurement the lag is ~1.4 m, docs/controllers.md)
    v = reduced_vehicle()
    r = fly(v, lambda t: ramp(t, ff=False), 50.0)
    x = r.est_pos[:, 0]
    overshoot = (x.max() - 10.0) / 10.0 * 100.0
    ref = np.array([ramp(t, False)[0]["pos"][0] for t in r.t])
    lag = (ref - x)[r.t < 12.0].max()
    assert 10.0 < overshoot < 14.0
    assert 1.0 < lag < 1.5
    assert abs(x[-1] - 10.0) < 0.05


def test_velocity_feed_forward_reduces_the_ramp_overshoot():
    v0, v1 = reduced_vehicle(), reduced_vehicle()
    without = fly(v0, lambda t: ramp(t, ff=False), 40.0).est_pos[:, 0].max()
    with_ff = fly(v1, lambda t: ramp(t, ff=True), 40.0).est_pos[:, 0].max()
    assert with_ff < without


def p_only_oscillation(vehicle: Callable[[ControllerGains], SimVehicle], kp: float, kick: float):
    """Ziegler-Nichols' first step at gain `kp`: a P-only speed loop kicked by a `kick` [m/s]
    speed setpoint for 1 s; (growth of the oscillation from 5-30 s to 30-60 s, its period;
    inf once it passed 10 kicks)."""
    cg = dataclasses.replace(ControllerGains(), vel_p=kp, vel_ti=1e4, vel_td=0.0)
    r = fly(
        vehicle(cg),
        lambda t: local_setpoint(
            pos=(np.nan, np.nan, 3.0), vel=(kick if t < 1.0 else 0.0, np.nan, 0.0), yaw=0.0
        ),
        60.0,
    )
    y = r.est_vel[:, 0]
    tail = r.after(30.0)
    early = r.after(5.0, 30.0)
    growth = np.abs(y[tail]).max() / max(np.abs(y[early]).max(), 1e-12)
    if np.abs(y).max() > 10 * kick:  # grown to saturation, where the ratio of peaks is about 1
        growth = math.inf
    crossings = np.nonzero(np.diff(np.sign(y[tail])) > 0)[0]
    period = float(np.mean(np.diff(r.t[tail][crossings]))) if len(crossings) > 2 else 0.0
    return growth, period


def critical_gain(
    vehicle: Callable[[ControllerGains], SimVehicle], lo: float, hi: float, kick: float
) -> tuple[float, float]:
    """(K_cr, T_cr) by bisection of the gain between a decaying `lo` and a growing `hi`."""
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        growth, _ = p_only_oscillation(vehicle, mid, kick)
        lo, hi = (mid, hi) if growth < 1.0 else (lo, mid)
    k_cr = 0.5 * (lo + hi)
    return k_cr, p_only_oscillation(vehicle, k_cr, kick)[1]


def test_critical_gain_of_the_speed_loop_is_near_the_papers():
    # model notes: ~0.34 and 2.7 s on the identified model (the paper measured 0.4, 2.5 s).
    k_cr, t_cr = critical_gain(reduced_vehicle, 0.2, 0.5, 0.2)
    assert k_cr == pytest.approx(0.34, abs=0.03)
    assert t_cr == pytest.approx(2.7, abs=0.25)


@pytest.mark.parametrize(
    ("xy_vel_gain", "k_cr", "t_cr"), [(10.0, 0.41, 2.35), (4.0, 0.89, 2.44), (12.0, 0.39, 2.32)]
)
def test_critical_gain_of_the_full_models_speed_loop(xy_vel_gain, k_cr, t_cr):
    # The paper's own experiment on the full model, noise and wind off, small kicks. With the
    # estimator's default GPS velocity gain (10 1/s) the speed estimate is nearly as late as
    # the GPS near the oscillation, and the loop oscillates at the paper's K_cr 0.4, T_cr
    # 2.5 s. With 4 1/s (this model's gain before) the accelerometers lead it there and the
    # loop held up to 0.89: over twice the paper's (docs/calibration.md).
    def quiet_vehicle(cg: ControllerGains) -> SimVehicle:
        p = SimParams(controller=cg)
        p = p.replace(
            environment=dataclasses.replace(p.environment, wind=False),
            estimator=dataclasses.replace(p.estimator, xy_vel_gain=xy_vel_gain),
            sensors=dataclasses.replace(
                p.sensors, gps_noise=False, imu_noise=False, baro_noise=False, mag_noise=False
            ),
        )
        return SimVehicle(p, position=(0, 0, 3.0), airborne=True)

    found = critical_gain(quiet_vehicle, 0.5 * k_cr, 1.5 * k_cr, 0.05)
    assert found == pytest.approx((k_cr, t_cr), rel=0.03)


# --- the altitude sliding mode on a point mass --------------------------------------------


def smc_step(cg: ControllerGains, target: float, seconds: float = 15.0):
    rec = to_record(cg)[0]
    cos_tilt_max = math.cos(math.radians(cg.tilt_max_deg))
    m, g = 0.5, 9.81
    z = zd = 0.0
    zs, us, ss = [], [], []
    for _ in range(int(seconds / DT)):
        u1, s1 = altitude_smc(target, 0.0, 0.0, z, zd, 1.0, m, g, rec, cos_tilt_max, True)
        zd += DT * (u1 / m - g)
        z += DT * zd
        zs.append(z)
        us.append(u1)
        ss.append(s1)
    return np.arange(1, len(zs) + 1) * DT, np.array(zs), np.array(us), np.array(ss)


def test_altitude_smc_step_has_no_steady_error_and_respects_the_climb_limit():
    cg = ControllerGains()
    t, z, _, s = smc_step(cg, 2.0)
    assert abs(z[-1] - 2.0) < 1e-3
    assert abs(s[-1]) < 1e-3
    climb = np.diff(z) / DT
    assert climb.max() <= cg.vel_z_max_up * 1.05
    over, settle = step_info(t, z, 2.0)
    assert over < 5.0
    assert settle < 7.0  # the paper: delay within 7 s


def test_boundary_layer_removes_the_chattering_of_sgn():
    smooth = smc_step(ControllerGains(), 1.0)[2]
    chatter = smc_step(dataclasses.replace(ControllerGains(), alt_pure_sign=True), 1.0)[2]
    flips = lambda u: int(np.sum(np.abs(np.diff(u)) > 0.2))  # noqa: E731
    assert flips(smooth[-5000:]) == 0
    assert flips(chatter[-5000:]) > 100


def test_altitude_smc_compensates_tilt():
    rec = to_record(ControllerGains())[0]
    c = math.cos(math.radians(rec.tilt_max_deg))
    level = altitude_smc(3.0, 0.0, 0.0, 3.0, 0.0, 1.0, 0.5, 9.81, rec, c, True)[0]
    tilted = altitude_smc(
        3.0, 0.0, 0.0, 3.0, 0.0, math.cos(0.2) * math.cos(0.1), 0.5, 9.81, rec, c, True
    )[0]
    assert level == pytest.approx(0.5 * 9.81)
    assert tilted == pytest.approx(0.5 * 9.81 / (math.cos(0.2) * math.cos(0.1)))
