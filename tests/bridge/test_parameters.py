"""The bridge's parameters through the endpoint's parameter protocol: what a PARAM_SET
changes reaches the bridge's loops and its estimator, and the loops' parameters set in
flight are put back when the vehicle is handed to its R/C pilot."""

from __future__ import annotations

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.param_codec import REAL32, encode_value


def param_set(f, name: str, value: float) -> None:
    msg = mavlink.MAVLink_param_set_message(
        1, 1, name.encode(), encode_value(value, REAL32), REAL32
    )
    f.ep.parameters._set(msg)


def test_the_estimators_gains_set_on_the_bridge_are_the_ones_it_uses(flights):
    f = flights()
    f.ready()
    param_set(f, "HB_EST_XY_KV", 4.0)
    param_set(f, "HB_EST_XY_KP", 0.5)
    gains = f.backend.estimator.gains
    assert (gains.xy_vel_gain, gains.xy_pos_gain) == pytest.approx((4.0, 0.5))
    assert f.ep.parameters.table.params.estimator == gains


def test_a_release_to_the_pilot_puts_back_the_gains_set_in_flight(flights):
    f = flights()
    f.take_off()
    own = f.backend.params.controller.vel_p
    param_set(f, "HB_VEL_P", 0.42)
    param_set(f, "HB_EST_XY_KV", 4.0)
    assert f.backend.loops._cg[0]["vel_p"] == pytest.approx(0.42)
    f.line.llp.config.serial_switch = False  # the pilot takes the vehicle
    f.run(2)
    assert not f.commander.armed and f.commander.released
    assert any(
        "Gains set in flight restored (flight over): HB_EST_XY_KV, HB_VEL_P" in t for t in f.texts
    )
    assert f.backend.params.controller.vel_p == pytest.approx(own)
    assert f.backend.loops._cg[0]["vel_p"] == pytest.approx(own)
    assert f.backend.estimator.gains.xy_vel_gain == pytest.approx(10.0)
