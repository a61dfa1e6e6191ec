"""Trajectories: the contract (pure functions of time), continuity, speed limits, the feed-
forward matching the motion, and refusals of impossible parameters."""

import math
import pickle

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import groundstation.trajectories as traj
from groundstation.flight.fence import Geofence
from groundstation.trajectories import (
    AltitudeStep,
    Circle,
    Excite,
    GoTo,
    Hover,
    Landing,
    Path,
    Rectangle,
    Setpoint,
    Takeoff,
    TrajectoryError,
    Waypoints,
)
from groundstation.trajectories.base import MAX_TURN_ACCEL
from groundstation.trajectories.catalog import plan

EXAMPLES = {
    "Hover": lambda: Hover((1, 2, 3), 5.0),
    "GoTo": lambda: GoTo((0, 0, 3), (10, 0, 3), 1.0),
    "AltitudeStep": lambda: AltitudeStep((0, 0, 3), 5.0, 10.0),
    "Takeoff": lambda: Takeoff((0, 0, 0), (0, 0, 3), 0.5),
    "Landing": lambda: Landing((0, 0, 3), (0, 0, 0), 0.5),
    "Rectangle": lambda: Rectangle((0, 0, 3), 6.0, 4.0, 0.5, laps=2),
    "Circle": lambda: Circle((0, 0, 3), 3.0, laps=2, speed=0.65),
    "Excite": lambda: Excite((0, 0, 3), "x", "chirp", 0.5, 2.0, 16.0),
    "Waypoints": lambda: Waypoints((0, 0, 3), [[3, 0], [3, 2], [0, 0]], 0.5, laps=2),
}


def test_every_trajectory_class_has_an_example():
    # a new trajectory in the package must be added here, and so gets all tests below
    names = {
        n for n in traj.__all__ if n not in ("Setpoint", "Trajectory", "TrajectoryError", "Path")
    }
    assert names == set(EXAMPLES)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_contract(name):
    t = EXAMPLES[name]()
    assert isinstance(t, traj.Trajectory)
    assert t.duration > 0 and math.isfinite(t.duration)
    for time in np.linspace(-1.0, t.duration + 1.0, 50):
        sp = t.sample(float(time))
        assert isinstance(sp, Setpoint)
        for v in (sp.pos, sp.vel, sp.acc):
            assert v.shape == (3,) and np.all(np.isfinite(v))
    end = t.sample(t.duration)
    np.testing.assert_allclose(end.vel, 0.0, atol=1e-9)  # every segment ends at rest
    assert t.sample(t.duration + 5.0).pos.tolist() == end.pos.tolist()


def finite_difference_error(t, dt=1e-4):
    """Largest |vel - d(pos)/dt| and |acc - d(vel)/dt| away from the (allowed) step at 0."""
    worst_v = worst_a = 0.0
    for time in np.linspace(dt, t.duration - dt, 400):
        a, b = t.sample(time - dt), t.sample(time + dt)
        worst_v = max(worst_v, np.abs((b.pos - a.pos) / (2 * dt) - t.sample(time).vel).max())
        worst_a = max(worst_a, np.abs((b.vel - a.vel) / (2 * dt) - t.sample(time).acc).max())
    return worst_v, worst_a


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_feed_forward_is_the_derivative_of_the_motion(name):
    wv, wa = finite_difference_error(EXAMPLES[name]())
    assert wv < 1e-3
    # stop corners switch the acceleration sharply, and so does an arc's centripetal part
    # where it meets a straight leg
    assert wa < 5e-2 or name in ("Rectangle", "Waypoints")


def test_a_goto_to_where_it_starts_is_refused_unless_it_holds():
    with pytest.raises(TrajectoryError, match="nothing to fly"):
        GoTo((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), 1.0)
    assert GoTo((1.0, 2.0, 3.0), (1.0, 2.0, 3.0), 1.0, hold=2.0).duration == 2.0


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.3, 4.0),
    st.floats(0.3, 3.0),
    st.floats(-20, 20),
    st.floats(-20, 20),
    st.floats(1, 10),
)
def test_goto_is_continuous_and_within_its_speed(speed, accel, x, y, z):
    assume((x, y, z) != (0.0, 0.0, 3.0))  # refused: see the test above
    g = GoTo((0.0, 0.0, 3.0), (x, y, z), speed, accel=accel)
    ts = np.linspace(0.0, g.duration, 300)
    pos = np.array([g.sample(t).pos for t in ts])
    vel = np.array([g.sample(t).vel for t in ts])
    assert np.linalg.norm(vel, axis=1).max() <= speed + 1e-9
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= speed * (ts[1] - ts[0]) + 1e-9
    np.testing.assert_allclose(pos[-1], (x, y, z), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(1.0, 10.0),
    st.floats(0.2, 1.5),
    st.integers(1, 3),
    st.sampled_from(["ccw", "cw"]),
    st.floats(-180, 180),
)
def test_circle_stays_on_its_circle_within_its_speed(radius, speed, laps, direction, angle):
    c = Circle(
        (1.0, -2.0, 3.0), radius, laps=laps, speed=speed, direction=direction, start_angle_deg=angle
    )
    for t in np.linspace(0, c.duration, 200):
        sp = c.sample(t)
        assert abs(np.linalg.norm(sp.pos[:2] - c.centre) - radius) < 1e-9
        assert np.linalg.norm(sp.vel) <= speed + 1e-9
    np.testing.assert_allclose(c.sample(c.duration).pos, (1.0, -2.0, 3.0), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(2.0, 20.0),
    st.floats(2.0, 20.0),
    st.floats(0.2, 2.0),
    st.sampled_from(["stop", "round"]),
    st.floats(-180, 180),
    st.integers(1, 3),
)
def test_rectangle_closes_and_keeps_its_speed(length, width, speed, corners, heading, laps):
    assume(corners == "stop" or speed * speed / 0.5 <= 0.5 * 9.81)  # else refused (below)
    r = Rectangle(
        (0.0, 0.0, 3.0),
        length,
        width,
        speed,
        laps=laps,
        corners=corners,
        corner_radius=0.5,
        heading_deg=heading,
    )
    ts = np.linspace(0, r.duration, 500)
    pos = np.array([r.sample(t).pos for t in ts])
    assert np.linalg.norm([r.sample(t).vel for t in ts], axis=1).max() <= speed + 1e-9
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= speed * (ts[1] - ts[0]) + 1e-9
    np.testing.assert_allclose(pos[-1], pos[0], atol=1e-9)
    assert np.ptp(pos[:, 2]) == 0.0


def test_round_corners_never_stop_on_the_way():
    r = Rectangle((0.0, 0.0, 3.0), 6.0, 4.0, 0.8, laps=1, corners="round", corner_radius=1.0)
    speeds = [np.linalg.norm(r.sample(t).vel) for t in np.linspace(3, r.duration - 3, 200)]
    assert min(speeds) == pytest.approx(0.8)


EIGHT = [[2, 1.5], [4, 0], [2, -1.5], [0, 0], [-2, 1.5], [-4, 0], [-2, -1.5], [0, 0]]


def test_a_figure_eight_rounds_each_corner_and_crosses_without_a_stop():
    w = Waypoints((0.0, 0.0, 3.0), EIGHT, 0.5, corner_radius=1.0, laps=2)
    times = np.linspace(0.0, w.duration, 20_000)
    sp = [w.sample(float(t)) for t in times]
    pos = np.array([s.pos for s in sp])
    speed = np.linalg.norm([s.vel for s in sp], axis=1)
    cruise = (times > 1.0) & (times < w.duration - 1.0)  # 0.5 s to speed up at 1 m/s^2
    assert speed[cruise].min() == pytest.approx(0.5) and speed.max() <= 0.5 + 1e-12
    assert np.ptp(pos[:, 2]) == 0.0 and pos[-1].tolist() == [0.0, 0.0, 3.0]
    for p in EIGHT[:3]:  # each corner is cut by the arc: r (1 / cos(turn / 2) - 1) at most
        gap = np.linalg.norm(pos[:, :2] - p, axis=1).min()
        assert 0.05 < gap < 1.0 * (1 / math.cos(math.radians(106.3 / 2)) - 1) + 1e-3
    crossing = np.linalg.norm(pos[:, :2], axis=1) < 1e-3
    assert speed[crossing & cruise].min() == pytest.approx(0.5)  # through the middle at speed
    turning = np.array([abs(np.cross(s.vel, s.acc)[2]) for s in sp]) / 0.5  # across the path
    assert turning.max() == pytest.approx(0.5**2 / 1.0)  # v^2 / r: the feed-forward's part


@given(
    st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=6),
    st.floats(0.1, 2.0),
    st.floats(0.2, 3.0),
)
@settings(max_examples=40, deadline=None)
def test_waypoints_are_continuous_and_within_the_vehicles_limits(points, speed, radius):
    try:
        w = Waypoints((0.0, 0.0, 2.0), [list(p) for p in points], speed, corner_radius=radius)
    except TrajectoryError:
        assume(False)  # a corner that does not fit, a leg of no length: refused, as they must be
    dt = w.duration / 4000
    pos = np.array([w.sample(k * dt).pos for k in range(4001)])
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= speed * dt + 1e-9
    np.testing.assert_allclose(pos[-1, :2], points[-1], atol=1e-9)
    for k in range(0, 4001, 50):
        s = w.sample(k * dt)
        assert np.linalg.norm(s.vel) <= speed + 1e-9
        v = np.linalg.norm(s.vel)
        across = abs(np.cross(s.vel, s.acc)[2]) / v if v > 0 else 0.0  # v^2 / r in a turn
        assert across <= MAX_TURN_ACCEL + 1e-9


def test_a_path_joins_segments_and_refuses_gaps():
    hover = Hover((0, 0, 3), 10.0)
    ramp = GoTo((0, 0, 3), (10, 0, 3), 1.0, hold=5.0)
    step = AltitudeStep((10, 0, 3), 5.0, 10.0)
    p = Path((("hover", hover), ("ramp", ramp), ("step", step)))
    assert p.duration == pytest.approx(10.0 + ramp.duration + 10.0)
    assert p.segment_at(5.0) == 0 and p.segment_at(12.0) == 1 and p.segment_at(1e9) == 2
    assert p.sample(p.duration).pos.tolist() == [10.0, 0.0, 5.0]
    with pytest.raises(TrajectoryError, match="ramp: starts at"):
        Path((("hover", hover), ("ramp", GoTo((1, 0, 3), (10, 0, 3), 1.0))))


@pytest.mark.parametrize(
    "make,field",
    [
        (lambda: GoTo((0, 0, 3), (1, 0, 3), -1.0), "speed"),
        (lambda: GoTo((0, 0, 3), (1, 0, 3), 1.0, accel=0), "accel"),
        (lambda: GoTo((0, 0, 3), (0, 0, 3), 1.0), "end"),
        (lambda: GoTo((0, 0, 3), (1, 0, math.nan), 1.0), "end"),
        (lambda: Hover((0, 0), 5.0), "position"),
        (lambda: Hover((0, 0, 3), 0.0), "duration"),
        (lambda: Circle((0, 0, 3), 3.0, speed=1.0, period=10.0), "speed"),
        (lambda: Circle((0, 0, 3), 1.0, speed=5.0), "speed"),
        (lambda: Circle((0, 0, 3), 3.0, speed=1.0, direction="left"), "direction"),
        (lambda: Rectangle((0, 0, 3), 6, 4, 0.5, laps=0), "laps"),
        (
            lambda: Rectangle((0, 0, 3), 6, 4, 0.5, corners="round", corner_radius=3),
            "corner_radius",
        ),
        (lambda: Rectangle((0, 0, 3), 6, 4, 0.5, corners="square"), "corners"),
        (lambda: AltitudeStep((0, 0, 3), 3.0, 5.0), "height"),
        (lambda: AltitudeStep((0, 0, 3), 0.1, 5.0), "height"),
        (lambda: Takeoff((0, 0, 0), (1, 0, 3), 0.5), "end"),
        (lambda: Landing((0, 0, 3), (0, 0, 1), 0.5), "end"),
        (lambda: Waypoints((0, 0, 3), [], 0.5), "points"),
        (lambda: Waypoints((0, 0, 3), [[1, 0, 3]], 0.5), "points"),
        (lambda: Waypoints((0, 0, 3), [[1, 0], [1, 0]], 0.5), "points"),  # no length
        (lambda: Waypoints((0, 0, 3), [[1, 0], [0, 0]], 0.5), "points"),  # back on itself
        (lambda: Waypoints((0, 0, 3), [[1, 0], [1, 1]], 0.5, corner_radius=2), "corner_radius"),
        (lambda: Waypoints((0, 0, 3), [[1, 0], [1, 1]], 2.0, corner_radius=0.5), "speed"),
        (lambda: Waypoints((0, 0, 3), [[1, 0], [1, 1]], 0.5, laps=2), "laps"),  # not closed
        (lambda: Waypoints((0, 0, 3), [[1, 0]], 0.5, laps=1.5), "laps"),
    ],
)
def test_impossible_parameters_are_refused_with_the_field(make, field):
    with pytest.raises(TrajectoryError) as info:
        make()
    assert info.value.field == field


def test_a_plan_is_built_from_where_it_begins_and_checked_against_the_limits():
    fence = Geofence(radius=20.0, height=10.0)
    values = {"x": "5", "y": "0", "height": "3", "speed": "1.5", "hold": "2"}
    p = plan("goto", values, (1.0, 2.0, 3.0), fence, max_speed=2.0)
    assert p.title == "go-to" and p.start == (1.0, 2.0, 3.0)
    assert p.path[0] == pytest.approx([1.0, 2.0, 3.0]) and p.path[-1] == pytest.approx([5, 0, 3])
    assert p.duration == p.trajectory.duration and pickle.loads(pickle.dumps(p)).key == "goto"
    with pytest.raises(TrajectoryError, match=r"asks for 1\.5 m/s, above the speed limit"):
        plan("goto", values, (1.0, 2.0, 3.0), fence, max_speed=1.0)
    with pytest.raises(TrajectoryError, match="leaves the geofence"):
        plan("goto", values | {"x": "25"}, (1.0, 2.0, 3.0), fence, max_speed=2.0)
    with pytest.raises(TrajectoryError, match="type: no trajectory 'spiral'"):
        plan("spiral", {}, (0.0, 0.0, 3.0), fence, max_speed=2.0)
