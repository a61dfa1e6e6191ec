"""`groundstation` with no subcommand: the operator's terminal UI, its options on the main
parser, the operator in a process of its own (`groundstation.console.host`) and the app
(`groundstation.tui`). With no --connect, on the simulated vehicle in that process.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from groundstation.commands.args import (
    EXIT_OK,
    UsageError,
    add_flight_options,
)
from groundstation.commands.fly import compile_simulator

__all__ = ["add_ui_options", "run_tui"]


def add_ui_options(parser: argparse.ArgumentParser) -> None:
    """The terminal UI's options, on the main parser."""
    ui = parser.add_argument_group(
        "terminal UI",
        "with no COMMAND, the operator's console opens: on the simulated "
        "vehicle in this process, or on --connect URL",
    )
    add_flight_options(ui)
    ui.add_argument(
        "--missions",
        type=Path,
        default=Path("missions"),
        metavar="DIR",
        help="the mission files offered (default: ./missions)",
    )
    ui.add_argument(
        "--model", choices=("full", "reduced"), default="full", help="the simulated vehicle's model"
    )


def run_tui(args: argparse.Namespace) -> int:
    """No subcommand: the terminal UI until the operator quits."""
    from groundstation.console.host import RemoteOperator
    from groundstation.tui.app import HummingbirdApp

    try:
        args.log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--log-dir {args.log_dir}: {exc.strerror or exc}") from None
    if not args.missions.is_dir():
        print(
            f"groundstation: no mission directory {args.missions}; open missions by path",
            file=sys.stderr,
        )
    # the screen is the terminal's: log lines go to a file, not through stderr
    root = logging.getLogger()
    for handler in list(root.handlers):
        root.removeHandler(handler)
    handler = logging.FileHandler(args.log_dir / "console.log", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    sim = None
    if args.connect is None:  # the embedded vehicle: the only path that loads the simulator
        from sim.server import ServerConfig

        compile_simulator()
        sim = ServerConfig(seed=args.seed, model=args.model)
    operator = RemoteOperator(
        args.connect,
        args.speed,
        sim=sim,
        log_dir=args.log_dir,
        log_file=args.log_dir / "console.log",
        signing_key=args.signing_key,
        impairment=args.impair,
    )
    try:
        HummingbirdApp(operator.api, missions_dir=args.missions).run()
    finally:
        operator.shutdown()
    return EXIT_OK
