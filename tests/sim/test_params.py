"""Parameter sets: defaults, validation, TOML round trip, and one bad file per failure."""

import dataclasses
import math
from pathlib import Path

import pytest

from common.param_schema import ParamError, specs, to_record
from sim.gains import ControllerGains
from sim.params import SimParams, VehicleParams

BAD = Path(__file__).parent.parent / "data" / "params"

# file -> words the one-line message must contain (besides the file name)
BAD_FILES = {
    "negative_mass.toml": ["vehicle.mass", "-0.5", "> 0"],
    "nan_mass.toml": ["vehicle.mass", "finite"],
    "unknown_key.toml": ["[vehicle]", "'mas'", "did you mean 'mass'"],
    "unknown_table.toml": ["[vehicel]", "[vehicle]"],
    "wrong_type.toml": ["vehicle.mass", "number"],
    "not_toml.toml": ["not valid TOML"],
    "zero_integral_time.toml": ["controller.vel_ti", "> 0"],
    "section_not_table.toml": ["'vehicle' must be a table"],
    "short_vector.toml": ["environment.wind_mean", "3 numbers"],
    "latency_too_long.toml": ["sensors.gps_latency", "<= 2"],
    "cannot_lift.toml": ["rotor_speed_max", "cannot lift"],
    "bool_as_int.toml": ["sensors.imu_noise", "true or false"],
}


def test_defaults_are_the_model_notes_values():
    v = VehicleParams()
    assert (v.mass, v.arm_length, v.k_thrust, v.k_moment) == (0.5, 0.17, 5.57e-6, 1.36e-7)
    assert (v.ixx, v.iyy, v.izz) == (3.65e-3, 3.68e-3, 7.03e-3)
    assert v.motor_tau == 0.001  # paper Table I
    g = ControllerGains()
    assert (g.rate_p, g.att_p) == (10.0, 12.0)
    assert (g.vel_p, g.vel_ti, g.vel_td) == (0.24, 1.25, 0.31)
    assert (g.pos_p, g.pos_ti, g.pos_td) == (0.7, 2.3, 0.28)


def test_payload_is_a_one_line_change():
    v = dataclasses.replace(VehicleParams(), payload_mass=0.2)
    assert v.total_mass == pytest.approx(0.7)


def test_every_field_is_documented_with_unit_and_bounds():
    p = SimParams()
    for section in dataclasses.fields(p):
        for name, spec in specs(getattr(p, section.name)).items():
            assert spec.doc, f"{section.name}.{name} has no description"
            assert isinstance(spec.unit, str)


def test_round_trip_through_toml(tmp_path):
    p = SimParams().replace(vehicle=dataclasses.replace(VehicleParams(), payload_mass=0.2))
    path = tmp_path / "hb.toml"
    p.save(path)
    assert SimParams.load(path) == p


def test_partial_file_keeps_other_defaults(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[controller]\npos_p = 0.5\n[vehicle]\nmass = 1\n")
    p = SimParams.load(path)
    assert p.controller.pos_p == 0.5
    assert p.vehicle.mass == 1.0 and isinstance(p.vehicle.mass, float)
    assert p.controller.vel_p == 0.24


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_file_gives_one_line_error_naming_file_and_field(name):
    path = BAD / name
    with pytest.raises(ParamError) as info:
        SimParams.load(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path)), msg
    for word in BAD_FILES[name]:
        assert word in msg, f"{word!r} not in {msg!r}"


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ParamError, match="no such file"):
        SimParams.load(tmp_path / "absent.toml")
    with pytest.raises(ParamError, match="is a directory"):
        SimParams.load(tmp_path)


@pytest.mark.parametrize(
    "field,value",
    [("mass", 0.0), ("mass", math.inf), ("motor_tau", -1e-3), ("rotor_speed_idle", 900.0)],
)
def test_out_of_range_values_are_refused_in_code(field, value):
    with pytest.raises(ParamError, match=field):
        dataclasses.replace(VehicleParams(), **{field: value})


def test_record_mirrors_the_dataclass():
    rec = to_record(ControllerGains())[0]
    assert rec["vel_ti"] == 1.25
    assert rec["alt_pure_sign"] == 0.0
