"""Pacing: absolute schedules at any speed, and no waiting at all in fast mode."""

import math

import pytest

from sim.clock import Pacer


class FakeWall:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def clock(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


def test_real_time_waits_for_the_wall_clock():
    wall = FakeWall()
    p = Pacer(1.0, clock=wall.clock, sleep=wall.sleep)
    p.restart(0.0)
    for k in range(1, 101):
        wall.now += 0.004  # the step itself costs 4 ms of a 20 ms period
        p.wait_until(0.02 * k)
    assert wall.now == pytest.approx(100.0 + 2.0)
    assert all(s == pytest.approx(0.016) for s in wall.slept)


def test_speed_n_runs_n_times_faster_and_never_drifts():
    wall = FakeWall()
    p = Pacer(10.0, clock=wall.clock, sleep=wall.sleep)
    p.restart(0.0)
    wall.now += 0.5  # a long stall: late by 0.5 - 0.002 s
    late = p.wait_until(0.02)
    assert late == pytest.approx(0.498)
    p.wait_until(10.0)  # the schedule is absolute: no catch-up drift
    assert wall.now == pytest.approx(100.0 + 1.0)


def test_fast_mode_never_sleeps():
    wall = FakeWall()
    p = Pacer(math.inf, clock=wall.clock, sleep=wall.sleep)
    for k in range(100):
        assert p.wait_until(k) == 0.0
    assert wall.slept == []
