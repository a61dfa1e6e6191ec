"""The `report`, `identify` and `tune` subcommands: the paper's method on flight logs and on
a vehicle (`groundstation.analysis`). Every bad input ends in one line and exit status 2;
a vehicle that fails during `tune` in 3; the input logs are only read.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.cli import (
    EXIT_CHECK_FAILED,
    EXIT_LINK,
    EXIT_OK,
    UsageError,
    add_link_options,
    link_argument,
    seed_argument,
    speed_argument,
)

if TYPE_CHECKING:
    from groundstation.flight.session import Session
    from groundstation.mission.runner import Progress
    from groundstation.mission.schema import Mission

RULE_NAMES = ("zn", "tyreus-luyben", "simc")
"""`groundstation.tune.rules.RULES`, named here so the parser needs no scipy."""

__all__ = ["add_analysis_parsers", "run_identify", "run_report", "run_tune"]


def add_analysis_parsers(sub: argparse._SubParsersAction) -> None:
    """The `report` and `identify` subcommands."""
    report = sub.add_parser(
        "report",
        help="metrics, plots and a Markdown report of flight logs",
        description="Judge flight logs (tlogs of this ground station, MAVProxy or "
        "QGroundControl) as the paper judges its flights: per segment the steady error, "
        "overshoot, delay and tracking error, the mission's checks again, plots like "
        "Figs. 5-11 (several logs overlaid) and report.md. Segments come from the "
        "flight's summary.json or --mission, else from the setpoints alone.",
    )
    report.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="tlog files")
    report.add_argument("--mission", type=Path, metavar="FILE", help="the mission flown")
    report.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the plots and report.md go (default: report/ beside the first log)",
    )
    report.add_argument("--json", action="store_true", help="print JSON instead of the table")
    report.set_defaults(run=run_report)

    identify = sub.add_parser(
        "identify",
        help="fit the paper's loop models to a flight log (Tables I and II)",
        description="Fit the speed loop STF = K/(tau s + 1) e^(-L s) from attitude to "
        "speed (Table II) or the rate loop C = K_a/(tau s + 1) (Table I) to a flight log, "
        "by output error, per excitation stretch and axis, with 95 % intervals. Fly "
        "missions/identify_speed.toml (or identify_rate.toml) to collect the data.",
    )
    identify.add_argument("log", type=Path, metavar="LOG", help="a tlog")
    identify.add_argument("--loop", choices=("speed", "rate"), required=True)
    identify.add_argument(
        "--axis", choices=("x", "y", "roll", "pitch"), help="one axis (default: every one)"
    )
    identify.add_argument("--mission", type=Path, metavar="FILE", help="the mission flown")
    identify.add_argument("--k-rp", type=float, help="the rate loop's P gain, if not logged")
    identify.add_argument("--json", action="store_true", help="print JSON instead of the table")
    identify.set_defaults(run=run_identify)

    tune = sub.add_parser(
        "tune",
        help="find the speed or position PID's gains by the Z-N experiment: a gain sweep or "
        "a relay",
        description="Find the speed or the position loop's ultimate gain K_cr and period "
        "T_cr, compute the PID gains by the rule chosen, show the step response they predict "
        "on the loop's model, and with --apply set them on the vehicle (read back). The "
        "sweep (the paper's, the speed loop's default) runs the speed loop as a P controller "
        "alone, kicked by its setpoint at rising gains until its oscillation barely dies "
        "out, then puts its gains back; the relay (the position loop's) closes the loop from "
        "the ground (a tilt or a speed of +-amplitude from the sign of the output), whose "
        "link delay makes it find a lower gain. The other axes are held. With no --connect, "
        "on the simulated vehicle in this process. Exit status: 0 gains found, 1 found but not "
        "applied (a K_p at or above K_cr), 2 bad input, 3 no result: no oscillation, a first "
        "gain above the vehicle's own, a diverging vehicle (aborted: hold, then land), a gain "
        "not put back, or a link failure.",
    )
    tune.add_argument("--loop", choices=("speed", "position"), required=True)
    tune.add_argument("--axis", choices=("x", "y"), default="x", help="x east or y north")
    tune.add_argument(
        "--method",
        choices=("sweep", "relay"),
        help="default: the sweep for the speed loop, the relay for the position (the sweep "
        "tunes the speed loop only)",
    )
    tune.add_argument("--rule", choices=RULE_NAMES, default="zn", help="default zn, the paper's")
    tune.add_argument("--apply", action="store_true", help="set the gains on the vehicle")
    tune.add_argument(
        "--kick", type=float, help="the sweep's kick to the speed setpoint [m/s] (default 0.3)"
    )
    tune.add_argument(
        "--start",
        type=float,
        help="the sweep's first P gain (default 0.2), well below the ultimate gain; each next "
        "is at most 1.2 times the last",
    )
    tune.add_argument(
        "--amplitude",
        type=float,
        help="the relay's amplitude: tilt [deg] for speed (default 5), speed [m/s] for "
        "position (default 0.3)",
    )
    tune.add_argument("--duration", type=float, help="seconds of relay (default 40)")
    tune.add_argument(
        "--connect", type=link_argument, metavar="URL", help="the vehicle (default: simulated)"
    )
    add_link_options(tune)
    tune.add_argument("--speed", type=speed_argument, default=1.0, metavar="1|N|max")
    tune.add_argument("--seed", type=seed_argument, default=0, help="the simulated vehicle's seed")
    tune.add_argument("--log-dir", type=Path, default=Path("logs"), metavar="DIR")
    tune.set_defaults(run=run_tune)


def run_report(args: argparse.Namespace) -> int:
    """`groundstation report`: read, judge, plot, write; the table (or JSON) on stdout."""
    from groundstation.analysis.flight_data import LogError
    from groundstation.analysis.report import analyse, as_json, table, write_report

    started = time.perf_counter()
    try:
        reports = analyse(list(args.logs), args.mission)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    out = args.out or args.logs[0].parent / "report"
    try:
        path = write_report(reports, out)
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
        rows_table,
    )

    axes = SPEED_AXES if args.loop == "speed" else RATE_AXES
    if args.axis and args.axis not in axes:
        raise UsageError(f"--axis {args.axis}: the {args.loop} loop's axes are {', '.join(axes)}")
    if args.k_rp is not None and not 0 < args.k_rp < 1e4:
        raise UsageError(f"--k-rp {args.k_rp:g}: must be a positive gain")
    try:
        rows = identify_log(args.log, args.loop, args.axis, args.mission, args.k_rp)
    except LogError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=2))
    else:
        sys.stdout.write(rows_table(rows))
    return EXIT_OK


def run_tune(args: argparse.Namespace) -> int:
    """`groundstation tune`: fly the sweep or the relay, compute the gains, maybe apply them."""
    from groundstation.cli import fly_mission
    from groundstation.tune.experiment import (
        ExperimentRunner,
        RelayRunner,
        SweepPlan,
        SweepRunner,
        tune_mission,
        tune_plan,
        tune_table,
    )

    try:
        plan = tune_plan(
            args.method, args.loop, args.axis, args.kick, args.start, args.amplitude, args.duration
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    mission = tune_mission(plan, args.seed)
    runners: list[ExperimentRunner] = []

    def make(m: Mission, session: Session, progress: Progress) -> ExperimentRunner:
        runner: ExperimentRunner
        if isinstance(plan, SweepPlan):
            runner = SweepRunner(m, session, progress, plan, args.rule, args.apply)
        else:
            runner = RelayRunner(m, session, progress, plan, args.rule, args.apply)
        runners.append(runner)
        return runner

    status, result = fly_mission(args, mission, f"# tune {plan}\n", "<tune>", make)
    runner = runners[0] if runners else None
    if result is None or runner is None:
        return status
    if isinstance(runner, SweepRunner) and result.params_kept:
        said = ", ".join(f"{n} (was {runner.own[n]:g})" for n in result.params_kept)
        print(
            f"groundstation tune: the vehicle still has the sweep's {said}: set them back "
            "before it flies again",
            file=sys.stderr,
        )
        return EXIT_LINK
    if runner.found is None:
        why = result.reason or runner.problem or "the experiment was not flown"
        print(f"groundstation tune: {why}", file=sys.stderr)
        return EXIT_LINK
    print(tune_table(runner.found, args.rule, args.loop, runner.applied))
    if runner.refused:
        print(f"groundstation tune: {runner.refused}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK if result.outcome.value == "completed" else EXIT_LINK
