"""The metrics behind a mission's checks, on synthetic responses with known answers."""

import math

import numpy as np
import pytest

from groundstation.mission.checks import CheckResult, Checks, evaluate, segment_metrics
from groundstation.trajectories import AltitudeStep, Circle, GoTo, Hover, Path

T = np.arange(0.0, 60.0, 0.02)


def test_perfect_tracking_has_zero_errors():
    path = Path(
        (("hover", Hover((0, 0, 3), 5.0)), ("ramp", GoTo((0, 0, 3), (10, 0, 3), 1.0, hold=20.0)))
    )
    pos = np.array([path.sample(t).pos for t in T])
    m = segment_metrics(T, pos, path, 1, Checks())
    assert m["tracking_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["steady_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["overshoot"] == 0.0
    assert m["delay"] == pytest.approx(0.0, abs=0.021)


def test_a_delayed_response_measures_its_delay_and_lag():
    ramp = GoTo((0, 0, 3), (10, 0, 3), 1.0, hold=20.0)
    path = Path((("ramp", ramp),))
    pos = np.array([ramp.sample(t - 1.5).pos for t in T])  # 1.5 s late
    m = segment_metrics(T, pos, path, 0, Checks())
    assert m["delay"] == pytest.approx(1.5, abs=0.03)
    assert m["tracking_error"] == pytest.approx(1.5, abs=0.02)  # 1.5 s at 1 m/s
    assert m["steady_error"] == pytest.approx(0.0, abs=1e-9)


def test_overshoot_is_a_percentage_of_the_move():
    ramp = GoTo((0, 0, 3), (10, 0, 3), 1.0, hold=20.0)
    path = Path((("ramp", ramp),))
    pos = np.array([ramp.sample(t).pos for t in T])
    pos[np.argmin(np.abs(T - 15.0)), 0] = 11.2  # 1.2 m past 10 m
    assert segment_metrics(T, pos, path, 0, Checks())["overshoot"] == pytest.approx(12.0)


def test_altitude_step_steady_error_uses_its_own_final_height():
    steps = Path(
        (("up", AltitudeStep((0, 0, 3), 5.0, 20.0)), ("down", AltitudeStep((0, 0, 5), 3.0, 20.0)))
    )
    t = np.arange(0, 40, 0.02)
    pos = np.array([[0.0, 0.0, 4.8 if x < 20 else 3.1] for x in t])
    up = segment_metrics(t, pos, steps, 0, Checks())
    down = segment_metrics(t, pos, steps, 1, Checks())
    assert up["steady_error"] == pytest.approx(0.2)
    assert down["steady_error"] == pytest.approx(0.1)


def test_tracking_error_skips_what_it_is_told_to():
    c = Circle((0, 0, 3), 3.0, laps=1, speed=0.5)
    path = Path((("circle", c),))
    t = np.arange(0, c.duration, 0.02)
    pos = np.array([c.sample(x).pos for x in t])
    pos[t < 2.0] += (0.8, 0, 0)  # a bad start
    assert segment_metrics(t, pos, path, 0, Checks())["tracking_error"] == pytest.approx(0.8)
    skipped = segment_metrics(t, pos, path, 0, Checks(skip=2.0))["tracking_error"]
    assert skipped == pytest.approx(0.0, abs=1e-9)


def test_the_3d_tracking_error_counts_the_height_and_the_horizontal_one_does_not():
    c = Circle((0, 0, 3), 3.0, laps=1, speed=0.5)
    path = Path((("circle", c),))
    t = np.arange(0, c.duration, 0.02)
    pos = np.array([c.sample(x).pos for x in t])
    pos[:, 2] += 0.4
    pos[:, 0] += 0.3
    m = segment_metrics(t, pos, path, 0, Checks(tracking_error_3d=0.45))
    assert m["tracking_error"] == pytest.approx(0.3)
    assert m["tracking_error_3d"] == pytest.approx(0.5)
    (result,) = evaluate(t, pos, path, [("circle", Checks(tracking_error_3d=0.45))])
    assert result.check == "tracking_error_3d" and result.unit == "m" and not result.passed


def test_evaluate_and_verdicts():
    ramp = GoTo((0, 0, 3), (10, 0, 3), 1.0, hold=20.0)
    path = Path((("ramp", ramp),))
    pos = np.array([ramp.sample(t - 1.0).pos for t in T])
    results = evaluate(T, pos, path, [("ramp", Checks(delay=3.0, tracking_error=0.5))])
    by = {r.check: r for r in results}
    assert by["delay"].passed and not by["tracking_error"].passed
    assert not CheckResult("s", "delay", 3.0, math.nan, "s").passed  # unmeasured fails
