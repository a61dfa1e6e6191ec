"""`groundstation keygen`: a new MAVLink 2 signing key file (`common.mavlink.signing`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from groundstation.commands.args import EXIT_OK, UsageError

__all__ = ["add_keygen_parser", "run_keygen"]


def add_keygen_parser(sub: argparse._SubParsersAction) -> None:
    """The `keygen` subcommand."""
    keygen = sub.add_parser(
        "keygen",
        help="make a MAVLink signing key",
        description="Write a new MAVLink 2 signing key (32 random bytes, as hex) to FILE, "
        "readable by its owner only; never over an existing file. Give the same file to "
        "the vehicle (sim, bridge) and the ground station (fly, tune, the UI) with "
        "--signing-key.",
    )
    keygen.add_argument("file", type=Path, metavar="FILE")
    keygen.set_defaults(run=run_keygen)


def run_keygen(args: argparse.Namespace) -> int:
    """`groundstation keygen`: a new signing key file."""
    from common.mavlink.signing import SigningKeyError, write_key

    try:
        write_key(args.file)
    except SigningKeyError as exc:
        raise UsageError(str(exc)) from None
    print(f"signing key written to {args.file}; keep it secret, copy it to the vehicle")
    return EXIT_OK
