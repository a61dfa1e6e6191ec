"""What every subcommand's parser shares: the exit statuses, the usage error, the argument
types that check a value as it is parsed (speed, seed, tlog path, signing key, impairment,
link URL), and the link options every command that opens a MAVLink link takes."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from common.mavlink.impair import Impairment

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_CHECK_FAILED",
    "EXIT_LINK",
    "EXIT_OK",
    "UsageError",
    "add_flight_options",
    "add_link_options",
    "impair_argument",
    "key_argument",
    "link_argument",
    "link_failure_status",
    "parse_speed",
    "seed_argument",
    "speed_argument",
    "tlog_argument",
    "writable",
]

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_LINK = 0, 1, 2, 3
MIN_SPEED, MAX_SPEED = 0.01, 1000.0
"""A paced speed factor's bounds (beyond them the clocks' arithmetic overflows; faster than
1000x is `max`, lockstep)."""
MAX_SEED = 2**31 - 1


class UsageError(Exception):
    """Bad input from the user: one line, exit status 2."""


def parse_speed(text: str) -> float:
    """'1', '10', '0.5' or 'max' (as fast as possible, returned as inf) -> speed factor."""
    if text.strip().lower() == "max":
        return math.inf
    try:
        speed = float(text)
    except ValueError:
        raise ValueError(f"speed must be a number or 'max', not {text!r}") from None
    if not MIN_SPEED <= speed <= MAX_SPEED:  # (NaN is neither)
        raise ValueError(
            f"speed must be from {MIN_SPEED:g} to {MAX_SPEED:g} times real time, or 'max', "
            f"not {text!r}"
        )
    return speed


def seed_argument(text: str) -> int:
    """--seed: an integer the random streams take (0 to 2^31 - 1, as a mission's seed)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be an integer, not {text!r}") from None
    if not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed must be from 0 to {MAX_SEED}, not {seed}")
    return seed


def tlog_argument(text: str) -> Path:
    """--tlog FILE: a file that can be written, checked now (the log opens only once the
    vehicle's link is up, and a bad path would end the run then)."""
    path = Path(text)
    try:
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: is a directory")
        ancestor = path.parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: {ancestor} is not a directory")
    except OSError as exc:  # (a directory it may not enter)
        raise argparse.ArgumentTypeError(f"{text}: {exc.strerror or exc}") from None
    if not os.access(path if path.exists() else ancestor, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: permission denied")
    return path


def writable(path: Path, option: str) -> None:
    """A file an option will write once the work is done, checked now: a `UsageError` if
    it is a directory or its directory does not exist."""
    if path.is_dir() or not path.parent.is_dir():
        where = "is a directory" if path.is_dir() else "has no such directory"
        raise UsageError(f"{option} {path}: {where}")


def speed_argument(text: str) -> float:
    try:
        return parse_speed(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def key_argument(text: str) -> bytes:
    """A signing key file that reads (`common.mavlink.signing`); a bad one is a usage error."""
    from common.mavlink.signing import SigningKeyError, read_key

    try:
        return read_key(text)
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def impair_argument(text: str) -> Impairment:
    """An impairment spec that parses (`common.mavlink.impair`); a bad one is a usage error."""
    from common.mavlink.impair import ImpairmentError, parse_impairment

    try:
        return parse_impairment(text)
    except ImpairmentError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_link_options(parser: argparse._ActionsContainer) -> None:
    """--signing-key and --impair, the same on every command that opens a MAVLink link."""
    parser.add_argument(
        "--signing-key",
        type=key_argument,
        metavar="FILE",
        help="sign every message with this key and accept only messages signed with it "
        "(MAVLink 2 signing; make one with `groundstation keygen FILE`)",
    )
    parser.add_argument(
        "--impair",
        type=impair_argument,
        metavar="SPEC",
        help="a bad radio on purpose, on what this end sends (and on what the in-process "
        "vehicle sends): loss=10%%,delay=50ms,jitter=20ms,duplicate=1%%,reorder=1%%,"
        "cut=30s+2s,seed=N; add ',both' to impair what this end receives instead of the "
        "in-process vehicle's end, or a real vehicle's downlink (udpout and serial links)",
    )


def add_flight_options(
    parser: argparse._ActionsContainer,
    seed_default: int | None = 0,
    seed_help: str = "the simulated vehicle's seed",
) -> None:
    """--connect, --speed, --log-dir and --seed, the same on every command that flies
    (`fly`, `tune`, the terminal UI), then the link options."""
    parser.add_argument(
        "--connect",
        type=link_argument,
        metavar="URL",
        help="the vehicle: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
        "DEVICE:BAUD (default: the simulated vehicle, in process)",
    )
    parser.add_argument(
        "--speed",
        type=speed_argument,
        default=1.0,
        metavar="1|N|max",
        help="real time, N times real time, or max (lockstep with the simulated vehicle: "
        "a 140 s mission in seconds)",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        default=Path("logs"),
        metavar="DIR",
        help="where flight logs go (default: ./logs)",
    )
    parser.add_argument("--seed", type=seed_argument, default=seed_default, help=seed_help)
    add_link_options(parser)


def link_argument(text: str) -> str:
    """A connection string that parses (a bad one is a usage error, before anything opens)."""
    from common.mavlink.links import LinkError, parse_link

    try:
        parse_link(text)
    except LinkError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def link_failure_status(exc: Exception) -> int:
    """The exit status for a link that did not open: bad input if the fault is in what was
    asked for (`LinkError.usage`), else a link failure."""
    return EXIT_BAD_INPUT if getattr(exc, "usage", False) else EXIT_LINK
