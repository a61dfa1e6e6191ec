"""`groundstation tune`: the Ziegler-Nichols experiment flown on a vehicle (`groundstation.
tune`: the gain sweep or the relay, flown as a mission), the gains each rule gives (a
table, or `--json`; kept in the flight's summary.json, plotted beside it), with
`--write-params` the rule's gains as a parameter file, and with --apply set on the vehicle.
Exit status 0 gains found, 1 found but not applied, 2 bad input, 3 no result (no
oscillation, a diverging vehicle, a gain not put back, a link failure).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.commands.args import (
    EXIT_CHECK_FAILED,
    EXIT_LINK,
    EXIT_OK,
    UsageError,
    add_flight_options,
    writable,
)
from groundstation.commands.fly import fly_mission

if TYPE_CHECKING:
    from groundstation.flight.session import Session
    from groundstation.mission.runner import Progress
    from groundstation.mission.schema import Mission
    from groundstation.tune.runners import ExperimentRunner

RULE_NAMES = ("zn", "tyreus-luyben", "simc")
"""`groundstation.tune.rules.RULES`, named here so the parser needs no scipy."""

__all__ = ["add_tune_parser", "run_tune"]


def add_tune_parser(sub: argparse._SubParsersAction) -> None:
    """The `tune` subcommand."""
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
        "--json",
        action="store_true",
        help="print the result as JSON (the flight's own lines go to stderr)",
    )
    tune.add_argument(
        "--write-params",
        type=Path,
        metavar="FILE",
        help="write the rule's gains to FILE: a [controller] table for `sim --params`, and "
        "the same as a mission's [params] lines",
    )
    add_flight_options(tune)
    tune.set_defaults(run=run_tune)


def run_tune(args: argparse.Namespace) -> int:
    """`groundstation tune`: fly the sweep or the relay, compute the gains, maybe apply them."""
    from groundstation.tune.plans import SweepPlan, tune_mission, tune_plan
    from groundstation.tune.runners import RelayRunner, SweepRunner

    try:
        plan = tune_plan(
            args.method, args.loop, args.axis, args.kick, args.start, args.amplitude, args.duration
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.write_params is not None:
        writable(args.write_params, "--write-params")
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

    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        status, result = fly_mission(args, mission, f"# tune {plan}\n", "<tune>", make)
    runner = runners[0] if runners else None
    if result is None or runner is None:
        return status
    if isinstance(runner, SweepRunner) and result.params_kept:
        said = ", ".join(f"{n} (its own {runner.own[n]:g})" for n in result.params_kept)
        print(
            f"groundstation tune: the sweep's {said} could not be put back from here; the "
            "vehicle puts its own back itself in a failsafe and as it disarms: read them "
            "before it flies again",
            file=sys.stderr,
        )
        return EXIT_LINK
    if runner.found is None:
        why = result.reason or runner.problem or "the experiment was not flown"
        print(f"groundstation tune: {why}", file=sys.stderr)
        return EXIT_LINK
    _report(args, runner)
    if runner.refused:
        print(f"groundstation tune: {runner.refused}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK if result.outcome.value == "completed" else EXIT_LINK


def _report(args: argparse.Namespace, runner: ExperimentRunner) -> None:
    """What was found: the table (or JSON), the plots beside the flight's log, and the
    parameter file asked for."""
    from groundstation.tune.param_file import write_param_file
    from groundstation.tune.plots import plot_tune
    from groundstation.tune.results import as_json, tune_table

    found = runner.found
    assert found is not None  # the caller returned otherwise
    if args.json:
        print(json.dumps(as_json(found, args.rule, args.loop, runner.applied), indent=2))
    else:
        print(tune_table(found, args.rule, args.loop, runner.applied))
    said = print if not args.json else lambda line: print(line, file=sys.stderr)
    tlog = runner.link.tlog
    if tlog is not None:
        try:
            plots = plot_tune(found, args.loop, tlog.path.parent)
            said(f"plots: {', '.join(str(p) for p in plots)}")
        except OSError as exc:
            print(f"groundstation tune: plots not written: {exc}", file=sys.stderr)
    if args.write_params is not None:
        gains = found.gains[args.rule]
        try:
            write_param_file(args.write_params, args.loop, args.rule, gains, found.oscillation)
        except OSError as exc:
            raise UsageError(f"--write-params {args.write_params}: {exc.strerror or exc}") from None
        said(f"gains ({args.rule}) written to {args.write_params}")
