"""The `replay` subcommand: a flight log's setpoints flown again on the simulated vehicle and
compared with the log (`groundstation.analysis.replay`, `replay_compare`). Exit status 0
done, 2 bad input (a log without setpoints or flown OFFBOARD stretch, one cut short before
it, from a vehicle that is not a multirotor, a bad parameter file: one line), 3 the
simulated vehicle could not fly the setpoints. The log is only read.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from groundstation.commands.args import EXIT_LINK, EXIT_OK, UsageError, seed_argument

__all__ = ["add_replay_parser", "run_replay"]


def add_replay_parser(sub: argparse._SubParsersAction) -> None:
    """The `replay` subcommand."""
    replay = sub.add_parser(
        "replay",
        help="fly a flight log's setpoints on the simulated vehicle and compare",
        description="Fly the setpoints a flight log recorded (any tlog: this ground "
        "station's, MAVProxy's, QGroundControl's) in its longest OFFBOARD stretch on the "
        "simulated vehicle, offline, at their own 50 Hz stamps, starting in the air where the "
        "log's vehicle was; then compare: per segment the RMS and maximum difference of "
        "position and speed, the speed loop identified on both, report's plots with the two "
        "overlaid, and replay.json. A simulator's log replayed with its own seed and model "
        "matches it to a millimetre once the start has settled (docs/analysis.md).",
    )
    replay.add_argument("log", type=Path, metavar="LOG", help="a tlog")
    replay.add_argument(
        "--model",
        choices=("full", "reduced"),
        help="the full model or the identified one (default: the log's, from its "
        "summary.json, else full)",
    )
    replay.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="the vehicle's parameter file, as `sim --params` takes it ([reduced]: the reduced "
        "model's loops, as `identify --write-params` writes them)",
    )
    replay.add_argument(
        "--seed",
        type=seed_argument,
        help="the simulated vehicle's seed (default: the log's, from its summary.json, else 0)",
    )
    replay.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the plots and replay.json go (default: replay/ beside the log)",
    )
    replay.set_defaults(run=run_replay)


def run_replay(args: argparse.Namespace) -> int:
    """`groundstation replay`: read, fly, compare, write; the table on stdout."""
    from groundstation.analysis.flight_data import LogError, load_flight
    from groundstation.analysis.replay import ReplayError, fly_replay
    from groundstation.analysis.replay_compare import (
        compare,
        comparison_table,
        write_comparison,
    )
    from groundstation.commands.fly import compile_simulator

    started = time.perf_counter()
    try:
        data = load_flight(args.log)
        compile_simulator()
        replay = fly_replay(data, args.params, args.seed, args.model)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    except ReplayError as exc:
        print(f"groundstation replay: {exc}", file=sys.stderr)
        return EXIT_LINK
    comparison = compare(replay)
    out = args.out or args.log.parent / "replay"
    try:
        written = write_comparison(comparison, out)
    except OSError as exc:
        raise UsageError(f"--out {out}: {exc.strerror or exc}") from None
    sys.stdout.write(comparison_table(comparison))
    print(f"replay: {written[-1]}, plots in {out} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK
