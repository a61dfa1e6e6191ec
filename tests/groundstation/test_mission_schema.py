"""Mission files: the shipped ones are valid; every bad file gets one line naming the file,
the line and the key; `groundstation check` exits 2 on them, without a traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.mission.schema import MissionError, load_mission, parse_mission

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "missions"
SHIPPED = sorted((ROOT / "missions").glob("*.toml"))

# file -> (line, words the message must contain)
BAD_FILES = {
    "unknown_key.toml": (5, ["segment 1 (hover)", "unknown key 'speeed'"]),
    "not_toml.toml": (2, ["not valid TOML"]),
    "negative_duration.toml": (5, ["segment 1 (hover): duration", "positive"]),
    "unknown_type.toml": (3, ["'hoover'", "did you mean 'hover'"]),
    "no_segments.toml": (0, ["at least one [[segment]]"]),
    "short_vector.toml": (4, ["segment 1 (goto): to", "three numbers"]),
    "missing_speed.toml": (2, ["missing 'speed'"]),
    "leaves_fence.toml": (0, ["geofence radius"]),
    "below_ground.toml": (0, ["segment 1:goto", "goes down to -3.00 m", "0.5 m minimum"]),
    "long_name.toml": (2, ["name", "1 to 64 characters"]),
    "boolean_coordinate.toml": (5, ["segment 1 (goto): to", "three numbers"]),
    "overshoot_on_hover.toml": (6, ["overshoot needs a move"]),
    "speed_and_period.toml": (2, ["either 'speed' or 'period'"]),
    "rate_too_high.toml": (3, ["link.setpoint_rate", "<= 200"]),
    "wrong_type.toml": (6, ["speed", "must be a number"]),
    "low_height.toml": (2, ["height", "0.5 to 100 m"]),
    "bad_model.toml": (3, ["vehicle.model", "'full', 'reduced'"]),
    "unknown_top.toml": (2, ["unknown key 'wind'"]),
    "circle_too_fast.toml": (5, ["speed", "more than the vehicle's"]),
    "not_utf8.toml": (0, ["cannot read"]),
    "bad_param_name.toml": (4, ["params.HB POS TI", "not a parameter name"]),
    "param_not_a_number.toml": (4, ["params.HB_POS_TI", "must be a number, not 'off'"]),
    "param_out_of_range.toml": (3, ["params.HB_POS_TI", "out of range"]),
    "param_takeoff_alt.toml": (3, ["params.MIS_TAKEOFF_ALT", "set by the mission's height"]),
    "waypoints_bad_point.toml": (
        5,
        ["segment 1 (waypoints): points", "point 2 must be two numbers [x, y]"],
    ),
    "waypoints_tight_corner.toml": (
        5,
        ["segment 1 (waypoints): corner_radius", "2 m does not fit between point 1 and point 2"],
    ),
}


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_missions_are_valid(path):
    m = load_mission(path)
    assert m.segments and m.duration > 0
    # the paper flew everything at 3 m; the *_fast missions go beyond it, at 2 and 5 m
    assert m.height == 3.0 or (path.stem.endswith("_fast") and m.height in (2.0, 5.0))


def test_bad_files_are_all_covered():
    assert {p.name for p in BAD.glob("*.toml")} == set(BAD_FILES)


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_file_gives_one_line_with_file_line_and_key(name):
    line, words = BAD_FILES[name]
    with pytest.raises(MissionError) as info:
        load_mission(BAD / name)
    msg = str(info.value)
    assert "\n" not in msg
    prefix = f"{BAD / name}:{line}:" if line else f"{BAD / name}:"
    assert msg.startswith(prefix), msg
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def test_check_command_exits_2_without_traceback():
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "groundstation",
            "check",
            str(BAD / "unknown_key.toml"),
            str(ROOT / "missions" / "smoke.toml"),
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "unknown key 'speeed'" in done.stderr
    assert "smoke.toml: ok" in done.stdout


def test_check_command_accepts_the_shipped_missions(capsys):
    assert main(["check", *map(str, SHIPPED)]) == 0
    assert capsys.readouterr().out.count(": ok:") == len(SHIPPED)


def test_missing_file(tmp_path):
    with pytest.raises(MissionError, match="no such file"):
        load_mission(tmp_path / "nope.toml")


def test_segments_chain_from_the_take_off_point():
    m = parse_mission("""
height = 4
[[segment]]
type = "goto"
to = [2, 0, 4]
speed = 1
[[segment]]
type = "circle"
radius = 1
speed = 0.5
""")
    first = m.segments[0].trajectory.sample(0.0).pos
    assert first.tolist() == [0.0, 0.0, 4.0]
    circle_start = m.segments[1].trajectory.sample(0.0).pos
    assert circle_start.tolist() == [2.0, 0.0, 4.0]
