"""The bridge's parameters through the endpoint's parameter protocol: what a PARAM_SET
changes reaches the bridge's loops and its estimator, the loops' parameters set in flight
are put back when the vehicle is handed to its R/C pilot, and the parameter file keeps
what was set across a restart."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib

import pytest

from bridge.param_file import ParamFile
from common.mavlink.dialect import mavlink
from common.mavlink.param_codec import REAL32, encode_value
from sim.params import SimParams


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


def test_the_parameter_file_keeps_what_differs_from_the_defaults(tmp_path):
    pf = ParamFile(tmp_path / "hb1.params.toml")
    assert pf.load() == SimParams() and pf.describe(pf.load()) == "defaults"  # no file yet
    p = SimParams()
    p = p.replace(controller=dataclasses.replace(p.controller, vel_p=0.3))
    pf.save(p)
    assert tomllib.loads(pf.path.read_text()) == {"controller": {"vel_p": 0.3}}
    assert pf.load() == p and pf.describe(p) == "HB_VEL_P 0.3"
    pf.save(SimParams())  # back to the defaults: an empty file
    assert pf.path.read_text().strip() == "" and pf.load() == SimParams()


def test_a_parameter_set_on_the_bridge_is_in_force_after_a_restart(flights, tmp_path):
    pf = ParamFile(tmp_path / "hb1.params.toml")
    f = flights(param_file=pf)
    f.ready()
    param_set(f, "HB_POS_P", 0.8)  # on the ground: kept
    assert pf.describe(pf.load()) == "HB_POS_P 0.8"
    again = flights(params=pf.load(), param_file=pf)  # the bridge restarted
    assert again.ep.parameters.table.params.controller.pos_p == pytest.approx(0.8)


def test_a_bad_parameter_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.params.toml"
    bad.write_text("[controller]\nvel_p = -1\n")
    done = subprocess.run(
        [sys.executable, "-m", "groundstation", "bridge", "--serial", "/dev/null", "--unchecked",
         "--params", str(bad)],
        check=False, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert str(bad) in done.stderr and "vel_p" in done.stderr
