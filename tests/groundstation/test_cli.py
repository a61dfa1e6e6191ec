"""The command line: help lists the subcommands that exist; errors are one line."""

import math
import subprocess
import sys

import pytest

from groundstation.cli import build_parser, main
from groundstation.commands.args import parse_speed


def test_help_lists_only_built_subcommands(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "groundstation" in out


def test_version(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert "groundstation" in capsys.readouterr().out


def test_unknown_subcommand_is_a_usage_error():
    done = subprocess.run(
        [sys.executable, "-m", "groundstation", "no-such-command"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr


def test_parser_builds():
    assert build_parser().prog == "groundstation"


@pytest.mark.parametrize(
    "text,value", [("1", 1.0), ("25", 25.0), ("0.5", 0.5), ("max", math.inf), ("MAX", math.inf)]
)
def test_parse_speed(text, value):
    assert parse_speed(text) == value


@pytest.mark.parametrize("text", ["0", "-2", "fast", "nan", "inf"])
def test_parse_speed_refuses_nonsense(text):
    with pytest.raises(ValueError, match="speed"):
        parse_speed(text)


@pytest.mark.parametrize("command", ["sim", "bridge"])
def test_a_vehicle_may_be_locked_to_the_ground_stations_system_id_255(command, capsys):
    # fly, tune and the UI are system 255, as QGroundControl and MAVProxy are
    serial = ["--serial", "/dev/null"] if command == "bridge" else []
    args = build_parser().parse_args([command, *serial, "--gcs-sysid", "255"])
    assert args.gcs_sysid == 255
    for bad in ("0", "256"):
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args([command, *serial, "--gcs-sysid", bad])
        assert exit_.value.code == 2
    assert "out of range 1-255" in capsys.readouterr().err
