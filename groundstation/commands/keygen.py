"""`groundstation keygen`: a new MAVLink 2 signing key file (`common.mavlink.signing`)."""

from __future__ import annotations

import argparse
import getpass
import sys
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
    keygen.add_argument(
        "--passphrase",
        action="store_true",
        help="derive the key from a passphrase asked for (or read from standard input), as "
        "MAVProxy does with 'signing key PASSPHRASE', so that MAVProxy can use it too",
    )
    keygen.set_defaults(run=run_keygen)


def run_keygen(args: argparse.Namespace) -> int:
    """`groundstation keygen`: a new signing key file."""
    from common.mavlink.signing import SigningKeyError, passphrase_key, write_key

    try:
        write_key(args.file, passphrase_key(_passphrase()) if args.passphrase else None)
    except SigningKeyError as exc:
        raise UsageError(str(exc)) from None
    print(f"signing key written to {args.file}; keep it secret, copy it to the vehicle")
    return EXIT_OK


def _passphrase() -> str:
    if not sys.stdin.isatty():
        return sys.stdin.readline().rstrip("\n")
    first = getpass.getpass("passphrase: ")
    if getpass.getpass("again: ") != first:
        raise UsageError("keygen: the two passphrases differ")
    return first
