"""The `groundstation` command line: one entry point, a subcommand per job.

`build_parser()` builds the parser; `main(argv)` parses, dispatches to one function per
subcommand and returns the exit status; `entrypoint()` is the console script. Every error a
user can cause ends in one line on stderr and a non-zero status, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import version

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_LINK = 0, 1, 2, 3


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists."""
    parser = argparse.ArgumentParser(
        prog="groundstation",
        description="Ground station, Hummingbird bridge and simulator for the AscTec "
                    "Hummingbird (Dong et al., 'Modeling and Control of a Quadrotor UAV "
                    "with Aerodynamic Concepts').")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {version('hummingbird-gcs')}")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    return EXIT_OK


def entrypoint() -> None:
    """Console-script entry point."""
    sys.exit(main())
