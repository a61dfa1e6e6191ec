"""Bad command lines and bad files given to them: each is refused with exit status 2 and one
line naming the argument or file and the problem, never a traceback (#12)."""

import socket
from pathlib import Path

import pytest

from groundstation.cli import main

ROOT = Path(__file__).resolve().parents[2]
SMOKE = str(ROOT / "missions" / "smoke.toml")
PARAMS = ROOT / "tests" / "data" / "params"
TLOG = str(ROOT / "tests" / "data" / "synthetic_flight.tlog")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Bad files of every kind a user passes by mistake."""
    d = tmp_path_factory.mktemp("bad")
    (d / "empty.toml").write_text("")
    (d / "binary.toml").write_bytes(bytes(range(256)))
    (d / "binary.tlog").write_bytes(bytes(range(256)) * 4)
    (d / "empty.tlog").write_bytes(b"")
    return d


# (argv, words the one line must contain); {d}: the bad files' directory
COMMAND_LINES = [
    (["no-such-command"], ["invalid choice", "no-such-command"]),
    (["fly"], ["required", "mission"]),
    (["fly", "{d}/missing.toml"], ["missing.toml", "no such file"]),
    (["fly", "{d}/empty.toml"], ["empty.toml", "at least one [[segment]]"]),
    (["fly", "{d}/binary.toml"], ["binary.toml", "cannot read"]),
    (["fly", "{d}"], ["is a directory"]),
    (["fly", SMOKE, "--connect", "foo://bar"], ["--connect", "not a link"]),
    (["fly", SMOKE, "--connect", "udp:nonsense"], ["--connect", "KIND:HOST:PORT"]),
    (["fly", SMOKE, "--connect", "udpin:0.0.0.0:70000"], ["--connect", "out of range"]),
    (["fly", SMOKE, "--connect", "tcp::5760"], ["--connect", "missing host"]),
    (["fly", SMOKE, "--connect", "/dev/ttyUSB0:12345"], ["--connect", "baud rate"]),
    (["fly", SMOKE, "--speed", "fast"], ["--speed", "'fast'"]),
    (["fly", SMOKE, "--speed", "-1"], ["--speed", "from 0.01 to 1000"]),
    (["fly", SMOKE, "--speed", "1e15"], ["--speed", "from 0.01 to 1000"]),  # overflowed
    (["fly", SMOKE, "--speed", "1e-12"], ["--speed", "from 0.01 to 1000"]),
    (["fly", SMOKE, "--speed", "nan"], ["--speed"]),
    (["fly", SMOKE, "--seed", "x"], ["--seed", "'x'"]),
    (["fly", SMOKE, "--seed", "-1"], ["--seed", "from 0 to 2147483647"]),
    (["sim", "--seed", "-1"], ["--seed", "from 0 to 2147483647"]),
    (["tune", "--loop", "speed", "--seed", "99999999999"], ["--seed", "from 0 to"]),
    (["fly", SMOKE, "--model", "toy"], ["--model", "'toy'"]),
    (["check", "{d}/missing.toml"], ["missing.toml", "no such file"]),
    (["check", "{d}/binary.toml"], ["binary.toml"]),
    (["--connect", "udpout:host"], ["--connect", "KIND:HOST:PORT"]),
    (["--speed", "0"], ["--speed", "from 0.01 to 1000"]),
    (["sim", "--mavlink", "foo"], ["--mavlink", "not a link"]),
    (["sim", "--tlog", "{d}"], ["--tlog", "is a directory"]),
    (["sim", "--tlog", "{d}/empty.toml/x.tlog"], ["--tlog", "is not a directory"]),
    (["bridge", "--serial", "/dev/null", "--tlog", "{d}"], ["--tlog", "is a directory"]),
    (["sim", "--asctec-serial", "tcp:127.0.0.1:99999"], ["--asctec-serial", "0-65535"]),
    (["sim", "--sysid", "0"], ["--sysid", "out of range 1-254"]),
    (["sim", "--sysid", "300"], ["--sysid", "out of range 1-254"]),
    (["sim", "--sysid", "one"], ["--sysid", "whole number"]),
    (["sim", "--speed", "0"], ["--speed", "from 0.01 to 1000"]),
    (["sim", "--params", "{d}/missing.toml"], ["missing.toml"]),
    (["sim", "--params", str(PARAMS / "not_toml.toml")], ["not_toml.toml"]),
    (["sim", "--params", str(PARAMS / "nan_mass.toml")], ["nan_mass.toml", "mass"]),
    (["sim", "--params", str(PARAMS / "negative_mass.toml")], ["negative_mass.toml", "mass"]),
    (["sim", "--params", str(PARAMS / "unknown_key.toml")], ["unknown_key.toml", "unknown"]),
    (["bridge"], ["required", "--serial"]),
    (["bridge", "--serial", "socket://127.0.0.1:99999"], ["socket://", "port from 1 to 65535"]),
    (["bridge", "--serial", "socket://foo"], ["socket://foo", "needs a host and a port"]),
    (["bridge", "--serial", "/dev/x", "--mavlink", "tcp:"], ["--mavlink"]),
    (["bridge", "--serial", "/dev/x", "--sysid", "-1"], ["--sysid"]),
    (["report"], ["required"]),
    (["report", "{d}/missing.tlog"], ["missing.tlog", "no such file"]),
    (["report", "{d}/binary.tlog"], ["binary.tlog", "not a tlog"]),
    (["report", "{d}/empty.tlog"], ["empty.tlog"]),
    (["report", TLOG, "--mission", "{d}/missing.toml"], ["missing.toml"]),
    (["identify", TLOG], ["required", "--loop"]),
    (["identify", TLOG, "--loop", "pitch"], ["--loop", "'pitch'"]),
    (["identify", "{d}/binary.tlog", "--loop", "speed"], ["binary.tlog", "not a tlog"]),
    (["identify", TLOG, "--loop", "speed", "--axis", "roll"], ["--axis roll"]),
    (["tune", "--loop", "nope"], ["--loop", "'nope'"]),
    (["tune", "--loop", "speed", "--rule", "magic"], ["--rule", "'magic'"]),
    (["tune", "--loop", "speed", "--connect", "bad"], ["--connect", "not a link"]),
    (["fly", SMOKE, "--impair", "loss=200%"], ["--impair", "loss=200%"]),
    (["fly", SMOKE, "--impair", "snow=1%"], ["--impair", "not an impairment"]),
    (["fly", SMOKE, "--speed", "max", "--impair", "delay=50ms"], ["--impair", "wall time"]),
    (["sim", "--impair", "cut=2s"], ["--impair", "START+LENGTH"]),
    (["fly", SMOKE, "--signing-key", "{d}/missing.key"], ["--signing-key", "no such key"]),
    (["keygen", "{d}/empty.toml"], ["exists already"]),
]


def run(argv: list[str], capsys) -> tuple[int, str]:
    try:
        status = main(argv)
    except SystemExit as done:  # argparse
        status = done.code
    return status, capsys.readouterr().err


def test_there_are_fifty_bad_command_lines():
    assert len(COMMAND_LINES) >= 50


@pytest.mark.parametrize(
    ("argv", "words"), COMMAND_LINES, ids=[" ".join(a)[-60:] for a, _ in COMMAND_LINES]
)
def test_a_bad_command_line_is_one_line_and_exit_2(argv, words, files, capsys):
    status, err = run([a.format(d=files) for a in argv], capsys)
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], f"{w!r} not in {lines[0]!r}"


@pytest.mark.parametrize("kind", ["udpin", "tcpin"])
def test_a_port_in_use_is_bad_input_named_as_such(kind, capsys):
    with socket.socket(
        socket.AF_INET, socket.SOCK_DGRAM if kind == "udpin" else socket.SOCK_STREAM
    ) as held:
        held.bind(("127.0.0.1", 0))
        if kind == "tcpin":
            held.listen()
        url = f"{kind}:127.0.0.1:{held.getsockname()[1]}"
        status, err = run(["sim", "--mavlink", url], capsys)
    assert status == 2
    assert (
        err.strip()
        == f"groundstation sim: cannot open {url}: the port is in use by another program"
    )
