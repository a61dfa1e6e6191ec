"""The `groundstation` command line: one entry point, a subcommand per job; with none, the
terminal UI (`groundstation [--connect URL]`).

`build_parser()` builds the parser; `main(argv)` parses, dispatches to one function per
subcommand and returns the exit status; `entrypoint()` is the console script. Every error a
user can cause ends in one line on stderr and a non-zero status, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import logging
import math
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from groundstation.commands.args import EXIT_BAD_INPUT, UsageError


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is a --help away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


class _Version(argparse._VersionAction):
    """--version, the installed package's looked up only when asked for: importlib.metadata
    costs every other command 13 ms to import."""

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        from importlib.metadata import version

        self.version = f"%(prog)s {version('hummingbird-gcs')}"
        super().__call__(parser, *args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand that exists."""
    from groundstation.commands.analysis import add_analysis_parsers
    from groundstation.commands.bridge import add_bridge_parser
    from groundstation.commands.fly import add_fly_parsers
    from groundstation.commands.keygen import add_keygen_parser
    from groundstation.commands.replay import add_replay_parser
    from groundstation.commands.search import add_search_parser
    from groundstation.commands.sim import add_sim_parser
    from groundstation.commands.sweep import add_sweep_parser
    from groundstation.commands.tune import add_tune_parser
    from groundstation.commands.ui import add_ui_options

    parser = _Parser(
        prog="groundstation",
        description="Ground station, Hummingbird bridge and simulator for the AscTec "
        "Hummingbird (Dong et al., 'Modeling and Control of a Quadrotor UAV "
        "with Aerodynamic Concepts').",
    )
    parser.add_argument("--version", action=_Version)
    add_ui_options(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_sim_parser(sub)
    add_bridge_parser(sub)
    add_analysis_parsers(sub)
    add_replay_parser(sub)
    add_tune_parser(sub)
    add_sweep_parser(sub)
    add_search_parser(sub)
    add_fly_parsers(sub)
    add_keygen_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default: sys.argv[1:]); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        from groundstation.commands.ui import run_tui

        args.command, args.run = "", run_tui
    logging.basicConfig(
        level=logging.INFO if getattr(args, "verbose", False) else logging.WARNING,
        format="%(asctime)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    impairment = getattr(args, "impair", None)
    if impairment is not None and impairment.timed and math.isinf(getattr(args, "speed", 1.0)):
        parser.error("--impair: delay, jitter and cut are wall time: not with --speed max")
    try:
        return args.run(args)
    except UsageError as exc:
        print(f"groundstation{' ' + args.command if args.command else ''}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def entrypoint() -> None:
    """Console-script entry point."""
    status = main()
    # The process ends: what is still alive goes with it. Frozen, it is out of the
    # interpreter's last collections, which scanned and freed, one by one, the 175,000
    # objects a flight leaves (0.1-0.2 s); atexit handlers still run and what no reference
    # cycle holds is still freed (every file this package writes is closed before this).
    gc.freeze()
    sys.exit(status)
