"""The vehicle's watch on offboard setpoints beyond its limits: counted, said sparingly."""

import itertools
import math

from autopilot.limits import SetpointLimits
from sim.gains import ControllerGains
from sim.setpoint import attitude_setpoint, local_setpoint

CG = ControllerGains()


def test_a_setpoint_flickering_across_a_limit_at_50_hz_is_said_once_a_second():
    limits = SetpointLimits()
    fast, slow = local_setpoint(vel=(9.0, 0.0, 0.0)), local_setpoint(vel=(1.0, 0.0, 0.0))
    said = []
    for i in range(500):  # 10 s, every other setpoint beyond the 6 m/s limit
        said += [(i * 0.02, text) for text in limits.check(fast if i % 2 else slow, CG, i * 0.02)]
    assert len(said) == 10
    assert all(b[0] - a[0] >= 1.0 for a, b in itertools.pairwise(said))
    assert limits.violations == 250


def test_each_limit_is_its_own_and_unset_axes_are_no_violation():
    limits = SetpointLimits()
    both = local_setpoint(vel=(0.0, 7.0, 2.0))  # speed and climb at once
    assert [t.split()[1] for t in limits.check(both, CG, 0.0)] == ["speed", "climb"]
    assert limits.check(local_setpoint(pos=(0.0, 0.0, 50.0)), CG, 5.0) == []  # far, no speed
    one_axis = local_setpoint(vel=(math.nan, 9.0, math.nan))  # east set, north not
    assert limits.check(one_axis, CG, 5.5) == ["Offboard speed 9.0 m/s limited to 6 m/s"]
    tilted = attitude_setpoint((math.cos(0.4), 0.0, math.sin(0.4), 0.0), 0.5)  # 45.8 deg
    assert limits.check(tilted, CG, 6.0) == ["Offboard tilt 46 deg limited to 35 deg"]
    assert limits.violations == 3
