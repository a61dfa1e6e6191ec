"""The `report` and `identify` subcommands: the paper's method on flight logs
(`groundstation.analysis`). Every bad input ends in one line and exit status 2 (and
`identify --write-params` with no fit identified, status 3); the input logs are only read.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.commands.args import EXIT_LINK, EXIT_OK, UsageError, writable

if TYPE_CHECKING:
    from groundstation.analysis.flight_identification import IdentRow

__all__ = ["add_analysis_parsers", "run_identify", "run_report"]


def add_analysis_parsers(sub: argparse._SubParsersAction) -> None:
    """The `report` and `identify` subcommands."""
    report = sub.add_parser(
        "report",
        help="metrics, plots and a Markdown report of flight logs",
        description="Judge flight logs (tlogs of this ground station, MAVProxy or "
        "QGroundControl) as the paper judges its flights: per segment the steady error, "
        "overshoot, delay and tracking error, the mission's checks again, plots like "
        "Figs. 5-11 (several logs overlaid; PNG and PDF) and report.md. Segments come from "
        "the flight's summary.json or --mission, else from the setpoints alone.",
    )
    report.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="tlog files")
    report.add_argument("--mission", type=Path, metavar="FILE", help="the mission flown")
    report.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the plots and report.md go (default: report/ beside the first log)",
    )
    report.add_argument(
        "--label",
        action="append",
        metavar="NAME",
        help="the name of a log in the plots' legends, once per log in their order "
        "(default: the flight's directory, or the file's name)",
    )
    report.add_argument(
        "--figure-numbers",
        action="store_true",
        help="name the paper's figure in each plot's title (Fig. 6 ...)",
    )
    report.add_argument("--json", action="store_true", help="print JSON instead of the table")
    report.set_defaults(run=run_report)

    identify = sub.add_parser(
        "identify",
        help="fit the paper's loop models to a flight log (Tables I and II)",
        description="Fit the speed loop STF = K/(tau s + 1) e^(-L s) from attitude to "
        "speed (Table II) or the rate loop C = K_a/(tau s + 1) (Table I) to a flight log, "
        "by output error, per excitation stretch and axis, with 95 % intervals that allow "
        "for correlated residuals, judged against the paper's ranges. Fly "
        "missions/identify_speed.toml (or identify_rate.toml) to collect the data.",
    )
    identify.add_argument("log", type=Path, metavar="LOG", help="a tlog")
    identify.add_argument("--loop", choices=("speed", "rate"), required=True)
    identify.add_argument(
        "--axis", choices=("x", "y", "roll", "pitch"), help="one axis (default: every one)"
    )
    identify.add_argument("--mission", type=Path, metavar="FILE", help="the mission flown")
    identify.add_argument("--k-rp", type=float, help="the rate loop's P gain, if not logged")
    identify.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="also plot each fit, measured against model with the residuals' "
        "autocorrelation, into DIR (PNG and PDF)",
    )
    identify.add_argument("--json", action="store_true", help="print JSON instead of the table")
    identify.add_argument(
        "--write-params",
        type=Path,
        metavar="FILE",
        help="write the fitted speed loop (the mean of the identified fits) as the reduced "
        "model's [reduced] table, which `sim --params` and `replay --params` read",
    )
    identify.set_defaults(run=run_identify)


def run_report(args: argparse.Namespace) -> int:
    """`groundstation report`: read, judge, plot, write; the table (or JSON) on stdout."""
    from groundstation.analysis.flight_data import LogError
    from groundstation.analysis.report import analyse, as_json, table, write_report

    started = time.perf_counter()
    if args.label and len(args.label) != len(args.logs):
        raise UsageError(
            f"--label: {len(args.label)} given for {len(args.logs)} logs (one per log)"
        )
    try:
        reports = analyse(list(args.logs), args.mission, args.label)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    out = args.out or args.logs[0].parent / "report"
    try:
        path = write_report(reports, out, args.figure_numbers)
    except OSError as exc:
        raise UsageError(f"--out {out}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(as_json(reports), indent=2))
    else:
        print(table(reports), end="")
        print(f"report: {path} ({time.perf_counter() - started:.1f} s)")
    return EXIT_OK


def run_identify(args: argparse.Namespace) -> int:
    """`groundstation identify`: the table of fits."""
    from groundstation.analysis.flight_data import LogError
    from groundstation.analysis.flight_identification import (
        RATE_AXES,
        SPEED_AXES,
        identify_log,
        plot_rows,
        rows_table,
    )

    axes = SPEED_AXES if args.loop == "speed" else RATE_AXES
    if args.axis and args.axis not in axes:
        raise UsageError(f"--axis {args.axis}: the {args.loop} loop's axes are {', '.join(axes)}")
    if args.k_rp is not None and not 0 < args.k_rp < 1e4:
        raise UsageError(f"--k-rp {args.k_rp:g}: must be a positive gain")
    target = args.write_params
    if target is not None:
        if args.loop != "speed":
            raise UsageError("--write-params: the speed loop's fit only (--loop speed)")
        writable(target, "--write-params")
    try:
        rows = identify_log(args.log, args.loop, args.axis, args.mission, args.k_rp)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    if args.out is not None:
        try:
            plots = plot_rows(rows, args.out)
        except OSError as exc:
            raise UsageError(f"--out {args.out}: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=2))
    else:
        sys.stdout.write(rows_table(rows))
        if args.out is not None:
            print(f"plots: {', '.join(str(p) for p in plots)}")
    if target is not None:
        return _write_twin(args.log, rows, target, args.json)
    return EXIT_OK


def _write_twin(log: Path, rows: list[IdentRow], target: Path, quiet: bool) -> int:
    """`identify --write-params`: the fitted speed loop as a [reduced] table; exit status 3
    when no fit identifies it."""
    from groundstation.analysis.flight_identification import twin_params
    from groundstation.tune.param_file import table_text

    try:
        values, used = twin_params(rows)
    except ValueError as exc:
        print(f"groundstation identify: --write-params: {exc}", file=sys.stderr)
        return EXIT_LINK
    comments = [
        f"groundstation identify {log} --loop speed: the reduced model's speed loop, "
        "the mean of the identified fits",
        f"(fits: {', '.join(f'{r.stretch} {r.axis}' for r in used)}); for `groundstation sim "
        "--params FILE --model reduced` and `groundstation replay LOG --params FILE --model "
        "reduced`",
    ]
    try:
        target.write_text(table_text(comments, "reduced", values), encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"--write-params {target}: {exc.strerror or exc}") from None
    said = ", ".join(f"{k} {v:.4g}" for k, v in values.items())
    print(f"reduced model ({said}) written to {target}", file=sys.stderr if quiet else sys.stdout)
    return EXIT_OK
