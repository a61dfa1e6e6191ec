"""The bridge's estimate from what the LLP reports: attitude and height as the LLP gives them
(in either firmware's axes), the origin from the first 3D fix, the horizontal complementary
filter pulled to the fix, restarts after silence or a lost fix, the gate on fixes that jump,
and a height kept continuous over a firmware's re-zero."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asctec import units
from asctec.packets import GpsData, ImuCalcData
from bridge.estimator import MAX_GAP, POSITION_TIMEOUT, REGATE, BridgeEstimator
from common.frames import local_to_geodetic
from sim.gains import EstimatorGains

ORIGIN = (31.0252, 121.4337, 5.0)


def imu(roll=0.0, pitch=0.0, yaw=0.0, height=0.0, climb=0.0, axes: units.Axes = "ned"):
    nick, rl, yw = units.attitude_to_llp(roll, pitch, yaw, axes)
    ax, ay, az = units.specific_force_to_llp(np.array([0.0, 0.0, units.G]), axes)
    return ImuCalcData(
        angle_nick=nick,
        angle_roll=rl,
        angle_yaw=yw,
        acc_x_calib=ax,
        acc_y_calib=ay,
        acc_z_calib=az,
        height=round(height * 1000),
        dheight=round(climb * 1000),
        height_reference=round(height * 1000),
    )


def fix(east=0.0, north=0.0, ve=0.0, vn=0.0, status=0x03) -> GpsData:
    lat, lon, alt = local_to_geodetic((east, north, 0.0), ORIGIN)
    return GpsData(
        latitude=round(lat * 1e7),
        longitude=round(lon * 1e7),
        height=round(alt * 1e3),
        speed_x=round(ve * 1e3),
        speed_y=round(vn * 1e3),
        horizontal_accuracy=1500,
        num_sv=9,
        status=status,
    )


@pytest.mark.parametrize("axes", ["ned", "ccny"])
def test_attitude_and_height_are_the_llps(axes):
    est = BridgeEstimator(axes, EstimatorGains())
    roll, pitch, yaw = math.radians(5), math.radians(-3), math.radians(120)
    est.take_imu(10.0, imu(0, 0, 0, height=12.0, axes=axes))  # the LLP's zero, not ours
    est.take_imu(10.025, imu(roll, pitch, yaw, height=12.01, climb=0.4, axes=axes))
    assert est.euler == pytest.approx((roll, pitch, yaw), abs=1e-4)
    assert est.pos[2] == pytest.approx(12.01) and est.vel[2] == pytest.approx(0.4)
    assert est.heading_ok and est.imu_time == 10.025


def test_a_height_zeroed_by_the_firmware_stays_continuous():
    est = BridgeEstimator("ned", EstimatorGains())
    est.take_imu(0.0, imu(height=0.8))
    est.take_imu(0.025, imu(height=0.0))  # SDK 3 zeroes the height at motor start
    assert est.pos[2] == pytest.approx(0.8) and est.baro_height == pytest.approx(0.8)
    est.take_imu(0.05, imu(height=0.5, climb=20.0))  # a climb that explains the change
    assert est.pos[2] == pytest.approx(1.3)


def test_the_first_3d_fix_is_the_origin_and_a_2d_one_is_not():
    est = BridgeEstimator("ned", EstimatorGains())
    est.take_fix(fix(status=0x01), 0.0)
    assert est.origin is None and not est.initialized and est.gps.fix_type == 0
    est.take_fix(fix(), 0.2)
    assert est.origin == pytest.approx(ORIGIN, abs=1e-6)
    assert est.initialized and est.gps.fix_type == 3 and est.gps.samples == 2
    assert est.position_ok(0.3) and not est.position_ok(0.2 + POSITION_TIMEOUT + 0.1)
    est.take_fix(fix(status=0x00), 0.4)
    assert not est.initialized and not est.position_ok(0.4)  # a lost fix: no estimate


def test_a_fix_that_jumps_is_rejected_until_it_persists():
    est = BridgeEstimator("ned", EstimatorGains(), origin=ORIGIN)
    est.take_fix(fix(), 0.0)
    est.take_imu(0.0, imu())
    t = 0.0
    while t < REGATE - 0.2:
        t += 0.2
        est.take_fix(fix(east=15.0), t)  # 15 m off with HDOP 1.5: rejected
        est.take_imu(t, imu())
        # one bad fix is not a lost position; a second of them is
        assert est.position_ok(t) == (t <= POSITION_TIMEOUT + 1e-9)
        assert est.pos[0] == pytest.approx(0.0, abs=1e-6)  # not pulled to a stale fix
    assert est.rejected >= 13 and est.resets == 0
    est.take_fix(fix(east=15.0), REGATE + 0.2)  # it persists: a receiver that really moved
    assert est.resets == 1 and est.pos[0] == pytest.approx(15.0, abs=1e-3)
    assert est.position_ok(REGATE + 0.2)
    rejected = est.rejected
    est.take_fix(fix(east=15.0, ve=1.5), REGATE + 0.4)  # 1.5 m/s off at 1.5 m/s: taken
    assert est.rejected == rejected
    est.take_fix(fix(east=15.0, ve=5.0), REGATE + 0.6)  # 5 m/s off at 5 m/s: rejected
    assert est.rejected == rejected + 1


def test_the_horizontal_estimate_is_pulled_to_the_fix():
    gains = EstimatorGains()
    est = BridgeEstimator("ned", gains, origin=ORIGIN)
    est.take_fix(fix(), 0.0)
    est.take_imu(0.0, imu())
    t = 0.0
    for k in range(400):  # 10 s at 40 Hz, level: no acceleration
        if k % 8 == 0:  # a 5 Hz receiver: the vehicle is elsewhere, moving east
            est.take_fix(fix(east=2.0, ve=0.5), t)
        t += 0.025
        est.take_imu(t, imu())
    assert est.vel[0] == pytest.approx(0.5, abs=1e-3)
    # the position follows the fix (2 m) plus what the held velocity adds over the lag
    assert est.pos[0] == pytest.approx(2.0 + 0.5 / gains.xy_pos_gain, abs=0.02)
    assert est.pos[1] == pytest.approx(0.0, abs=1e-9)


def test_a_late_sample_pulls_towards_the_fix_but_not_past_it():
    gains = EstimatorGains(xy_pos_gain=50.0, xy_vel_gain=50.0)  # both at their maximum
    est = BridgeEstimator("ned", gains, origin=ORIGIN)
    est.take_fix(fix(), 0.0)
    est.take_imu(0.0, imu())
    est.take_fix(fix(east=1.0, ve=1.0), 0.05)
    est.take_imu(MAX_GAP - 0.01, imu())  # a serial hiccup: the longest gap integrated
    # gain x dt is 9.5: a first-order step would have thrown both 8.5 past the fix
    assert 0.9 < est.vel[0] <= 1.0 and 0.9 < est.pos[0] <= 1.01  # the fix, to its 1e-7 deg


def test_a_long_silence_is_not_integrated():
    est = BridgeEstimator("ned", EstimatorGains(), origin=ORIGIN)
    est.take_fix(fix(ve=1.0), 0.0)
    est.take_imu(0.0, imu())
    before = est.pos.copy()
    dt = est.take_imu(MAX_GAP + 0.1, imu())
    assert dt == pytest.approx(MAX_GAP + 0.1)
    assert est.pos == pytest.approx(before)  # nothing integrated over the gap
    est.take_imu(MAX_GAP + 0.125, imu())
    assert est.pos[0] > before[0]  # and the next sample goes on
